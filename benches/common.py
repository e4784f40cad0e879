"""Shared set-up of the sweep benchmarks: vehicle, sweep, CasADi model, timing and results."""

from __future__ import annotations

import json
import math
import os
import platform
import re
import statistics
import sys
import time
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

BENCH_DIR = Path(__file__).resolve().parent
REPO = BENCH_DIR.parent
# LADDER_SHARED, else ../shared beside the clone, else the repository's copy in tests/data
SHARED = Path(
    os.environ.get(
        "LADDER_SHARED",
        REPO.parent / "shared" if (REPO.parent / "shared").is_dir() else REPO / "tests" / "data",
    )
)
VEHICLE_PATH = Path(os.environ.get("LADDER_BENCH_VEHICLE", SHARED / "vehicles" / "alpha.toml"))
GENERATOR = REPO / "rust" / "ladder-eom" / "generator"
RESULTS = BENCH_DIR / "results"

# The identification sweep of issue 2 / MODEL.md sec. 9: theta 0 -> 2 pi -> 0 at 2 deg/s.
ALPHA = math.radians(55.0)  # elevation (rad)
LENGTH = 29.0  # ladder length (m)
PAYLOAD = 180.0  # cage payload (kg)
RATE = math.radians(2.0)  # swing rate (rad/s)
T_END = 2.0 * (2.0 * math.pi) / RATE  # 360 s
DT_OUT = 0.1  # output spacing (s)
STATIC_STEP_DEG = 5.0  # the static path's angle step

# Tolerances of every integrator in the comparison (CVODES' defaults in CasADi).
RTOL = 1e-6
ATOL = 1e-8

FORCE_NAMES = ("FO_RR", "FO_RL", "FO_FR", "FO_FL", "FW_RR", "FW_RL", "FW_FR", "FW_FL")


# ---------------------------------------------------------------------------------------------
# the sweep


def theta_of_t(t: Any) -> Any:
    """Swing angle (rad) of the sweep at time t (s): up at RATE to 2 pi, then back to 0."""
    return RATE * (T_END / 2 - np.abs(np.asarray(t, dtype=float) - T_END / 2))


def output_times(t_end: float = T_END, dt: float = DT_OUT) -> np.ndarray:
    """The output grid 0, dt, ..., t_end (inclusive)."""
    n = int(round(t_end / dt))
    return np.arange(n + 1) * dt


def poses_at(theta: np.ndarray) -> np.ndarray:
    """Poses (n, 5): theta, alpha, L, payload, alpha_rate_cmd (= 0) of the sweep."""
    theta = np.asarray(theta, dtype=float)
    n = theta.shape[0]
    return np.column_stack(
        [theta, np.full(n, ALPHA), np.full(n, LENGTH), np.full(n, PAYLOAD), np.zeros(n)]
    )


def pose_history(t_end: float = T_END) -> tuple[np.ndarray, np.ndarray]:
    """(t, poses (n, 5)) of the dynamic sweep on the 0.1 s grid."""
    t = output_times(t_end)
    return t, poses_at(theta_of_t(t))


def static_angles(step_deg: float = STATIC_STEP_DEG) -> np.ndarray:
    """0, step, ..., 360, ..., step, 0 degrees (145 angles at 5 degrees)."""
    up = np.arange(0.0, 360.0 + step_deg / 2, step_deg)
    return np.concatenate([up, up[-2::-1]])


def static_poses(step_deg: float = STATIC_STEP_DEG) -> np.ndarray:
    """Poses (n, 4) of the static path at step_deg steps, 0 -> 360 -> 0."""
    return poses_at(np.radians(static_angles(step_deg)))[:, :4]


def check_times(t_end: float, spacing_deg: float) -> np.ndarray:
    """Times on the output grid, every spacing_deg of swing, within [0, t_end]."""
    dt = math.radians(spacing_deg) / RATE
    return np.round(np.arange(0.0, t_end + 1e-9, dt) / DT_OUT) * DT_OUT


# ---------------------------------------------------------------------------------------------
# the vehicle and the CasADi model


def load_toml(path: Path = VEHICLE_PATH) -> dict[str, Any]:
    """The vehicle file, parsed."""
    with open(path, "rb") as f:
        return tomllib.load(f)


def generator_model() -> Any:
    """rust/ladder-eom/generator/model.py (the CasADi model builder) as a module."""
    if str(GENERATOR) not in sys.path:
        sys.path.insert(0, str(GENERATOR))
    import model

    return model


def model_constants(path: Path = VEHICLE_PATH) -> dict[str, np.ndarray]:
    """Numeric g (vehicle constants), nominal p and neutral extensions e of a vehicle file."""
    from ladder_fast.model.sim import Extensions

    mdl = generator_model()
    veh = load_toml(path)
    # the package's neutral vector (every factor 1, e.g. the damping factors e[28:40] too): a
    # hand-written copy here once left the CasADi model without damping when NE grew
    e = Extensions().vector()
    if e.shape != (mdl.NE,):
        raise RuntimeError(f"model.py has NE = {mdl.NE}, the package {e.shape[0]}")
    return {
        "g": np.asarray(mdl.geometry_vector(veh)),
        "p": np.asarray(mdl.nominal_p(veh)),
        "e": e,
    }


def sweep_load_params(vehicle: Any) -> tuple[float, float]:
    """(Fz, Mabs) of the sweep pose by the core's load model (MODEL.md sec. 6); u(theta) is then
    [Fz, Mabs sin theta, Mabs cos theta]."""
    import ladder_fast.model.sim as sim

    u = sim.pose_loads(vehicle, poses_at(np.array([0.0]))[:, :4])[0]
    return float(u[0]), float(math.hypot(u[1], u[2]))


# ---------------------------------------------------------------------------------------------
# agreement with the Rust static path


def static_reference(vehicle: Any, step_deg: float = 1.0) -> dict[str, np.ndarray]:
    """Rust static path over a full turn at step_deg: the force ranges of the sweep."""
    import ladder_fast.model.sim as sim

    th = np.radians(np.arange(0.0, 360.0 + step_deg / 2, step_deg))
    res = sim.simulate_static(vehicle, poses_at(th)[:, :4])
    y = np.asarray(res.y)
    return {"theta": th, "y": y, "force_range": y[:, :8].max(axis=0) - y[:, :8].min(axis=0)}


def compare_to_static(vehicle: Any, t: np.ndarray, y: np.ndarray) -> dict[str, Any]:
    """Deviation of a dynamic sweep's forces y (n, 16) at times t from the Rust static path at the
    same swing angles, per force, in % of that force's range over the sweep."""
    import ladder_fast.model.sim as sim

    ref = static_reference(vehicle)
    st = np.asarray(sim.simulate_static(vehicle, poses_at(theta_of_t(t))[:, :4]).y)
    dev = np.abs(np.asarray(y)[:, :8] - st[:, :8]) / ref["force_range"] * 100.0
    return {
        "angles_deg": [round(float(a), 3) for a in np.degrees(theta_of_t(t))],
        "times_s": [round(float(x), 3) for x in t],
        "max_dev_pct_of_range": {n: float(dev[:, i].max()) for i, n in enumerate(FORCE_NAMES)},
        "worst_pct": float(dev.max()),
        "worst_force": FORCE_NAMES[int(np.argmax(dev.max(axis=0)))],
        "worst_time_s": float(t[int(np.argmax(dev.max(axis=1)))]),
        "force_range_N": dict(zip(FORCE_NAMES, map(float, ref["force_range"]), strict=True)),
    }


def compare_trajectories(
    vehicle: Any, y_a: np.ndarray, y_b: np.ndarray, rows: slice | np.ndarray | None = None
) -> dict[str, Any]:
    """Largest force difference of two sweeps on the same time grid, in % of each force's range."""
    ref = static_reference(vehicle)
    a, b = np.asarray(y_a), np.asarray(y_b)
    if rows is not None:
        a, b = a[rows], b[rows]
    dev = np.abs(a[:, :8] - b[:, :8]) / ref["force_range"] * 100.0
    return {
        "max_dev_pct_of_range": {n: float(dev[:, i].max()) for i, n in enumerate(FORCE_NAMES)},
        "worst_pct": float(dev.max()),
        "worst_force": FORCE_NAMES[int(np.argmax(dev.max(axis=0)))],
    }


# ---------------------------------------------------------------------------------------------
# timing and bookkeeping


def median_time(
    fn: Callable[[], Any], repeats: int = 7, min_total: float = 0.0, max_repeats: int = 200
) -> dict[str, Any]:
    """Median wall time (time.perf_counter) of fn over at least `repeats` calls, more until
    `min_total` seconds have passed (at most max_repeats), after one untimed warm-up call."""
    fn()
    times: list[float] = []
    cpus: list[float] = []
    start = time.perf_counter()
    while len(times) < repeats or (
        time.perf_counter() - start < min_total and len(times) < max_repeats
    ):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        times.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    return {
        "median_s": statistics.median(times),
        "median_cpu_s": statistics.median(cpus),
        "min_s": min(times),
        "max_s": max(times),
        "repeats": len(times),
    }


def nproc() -> int:
    """Cores this process may run on (what `nproc` prints)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def cpu_model() -> str:
    """CPU model name from /proc/cpuinfo (or platform.processor())."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def machine_info() -> dict[str, Any]:
    """nproc, CPU model, load average and the versions that matter for the figures."""
    info: dict[str, Any] = {
        "nproc": nproc(),
        "cpu": cpu_model(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "loadavg_1min": os.getloadavg()[0] if hasattr(os, "getloadavg") else None,
        "date": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
    }
    for mod in ("scipy", "casadi", "ladder_fast"):
        try:
            info[mod] = __import__(mod).__version__
        except (ImportError, AttributeError):
            info[mod] = None
    return info


def busy_warning(info: dict[str, Any]) -> str | None:
    """A warning when other work loads the machine (wall times then come out inflated)."""
    load = info.get("loadavg_1min")
    if load is not None and load > 0.5 * info["nproc"]:
        return (
            f"WARNING: load average {load:.2f} on {info['nproc']} cores before the run: other "
            "processes share the cores, wall times will be inflated (compare the cpu times)"
        )
    return None


def machine_line(info: dict[str, Any]) -> str:
    """One line describing the machine."""
    return (
        f"machine: nproc={info['nproc']}, CPU {info['cpu']}, load avg (1 min) "
        f"{info['loadavg_1min']:.2f}; python {info['python']}, numpy {info['numpy']}, "
        f"scipy {info['scipy']}, casadi {info['casadi']}, ladder_fast {info['ladder_fast']}"
    )


def save_result(name: str, data: dict[str, Any], path: Path | None = None) -> Path:
    """Write data as benches/results/<name>.json (or to path)."""
    out = path or RESULTS / f"{name}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(data, indent=2, default=_json_default)
    out.write_text(_INNER_LIST.sub(_collapse, text) + "\n")
    return out


# an innermost JSON list of numbers (no nested brackets), spread over lines by indent=2
_INNER_LIST = re.compile(r"\[\s*(-?[0-9][^\[\]{}\"]*?)\s*\]", re.S)


def _collapse(m: re.Match[str]) -> str:
    return "[" + ", ".join(v.strip() for v in m.group(1).split(",")) + "]"


def load_result(name: str) -> dict[str, Any] | None:
    """benches/results/<name>.json, or None when absent or unreadable."""
    path = RESULTS / f"{name}.json"
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None


def _json_default(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(f"not JSON serialisable: {type(o)}")


def fmt_s(x: float | None) -> str:
    """A wall time for the table."""
    if x is None or not math.isfinite(x):
        return "n/a"
    if x >= 100:
        return f"{x:8.0f} s"
    if x >= 1:
        return f"{x:8.2f} s"
    if x >= 1e-3:
        return f"{x * 1e3:7.2f} ms"
    return f"{x * 1e6:7.1f} us"

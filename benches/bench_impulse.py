"""Benchmark: a 20 s impulse simulation with the ladder mode, Rust core vs CasADi CVODES."""

from __future__ import annotations

import argparse
import math
import os
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("RAYON_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import common as cm  # noqa: E402
import numpy as np  # noqa: E402

# The impulse test of MODEL.md sec. 9 as alpha_impulse_mode holds it: theta 90 deg, alpha 45 deg,
# L 24 m, 90 kg, the elevation at its maximum rate from 2.0 to 2.5 s, 20 s in all, outputs at
# the 50 Hz logging ticks; vehicle alpha with its nominal stiffness.
THETA = math.pi / 2
ALPHA0 = math.pi / 4
LENGTH = 24.0
PAYLOAD = 90.0
T_END = 20.0
DT_OUT = 0.02
PULSE = (2.0, 2.5)


def impulse_setup(vehicle: Any) -> dict[str, Any]:
    """The command, the output grid and the exact one-way load table (2 ms) of the test."""
    from ladder_fast.dynamics.ladder_mode import TABLE_DT, LadderPose, ladder_history

    rate = vehicle.ladder["elevation_rate_max"]
    t_cmd = np.array([0.0, PULSE[0], PULSE[1]])
    rate_cmd = np.array([0.0, rate, 0.0])
    pose = LadderPose(THETA, LENGTH, PAYLOAD)
    t_out = np.round(np.arange(0.0, T_END + DT_OUT / 2, DT_OUT), 9)
    n = int(round(T_END / TABLE_DT))
    t_tab = T_END * np.arange(n + 1) / n
    table = ladder_history(vehicle, pose, t_cmd, rate_cmd, ALPHA0, t_tab)
    return {
        "pose": pose,
        "t_cmd": t_cmd,
        "rate_cmd": rate_cmd,
        "t_out": t_out,
        "t_tab": t_tab,
        "u_tab": np.ascontiguousarray(table.u),
        "changes": np.array(PULSE),
    }


def default_tolerances() -> dict[str, float]:
    """rtol and atol of `simulate_dynamic`'s signature (the one place they are set)."""
    import inspect

    from ladder_fast.model import sim

    par = inspect.signature(sim.simulate_dynamic).parameters
    return {"rtol": par["rtol"].default, "atol": par["atol"].default}


def rust_run(vehicle: Any, s: dict[str, Any], t_end: float = T_END) -> dict[str, Any]:
    """The Rust chassis integrator on the tabulated load (stopping at the command changes), at
    the tolerances of `simulate_dynamic`'s defaults."""
    from ladder_fast import _core

    t_out = s["t_out"][s["t_out"] <= t_end + 1e-9]
    from ladder_fast.model.sim import stats_dict

    run = _core.simulate_load_table(
        vehicle.core, s["t_tab"], s["u_tab"], t_out, s["changes"], **default_tolerances()
    )
    return {
        "t": t_out,
        "x": run.x,
        "y": run.y,
        "events": run.events,
        "stats": stats_dict(run.stats),
    }


def casadi_run(vehicle: Any, s: dict[str, Any], t_end: float) -> dict[str, Any]:
    """The same chassis equations built by model.py with casadi.MX (contact switch by if_else
    inside the right-hand side, as a CasADi user writes it), the same tabulated load through a
    linear `interpolant`, integrated by CVODES (reltol 1e-6, abstol 1e-8) on the output grid."""
    import casadi as ca

    mdl = cm.generator_model()
    consts = cm.model_constants()
    m = mdl.build(ca.MX, flags_symbolic=False)
    t = ca.MX.sym("t")
    x = ca.MX.sym("x", mdl.NX)
    grid = [s["t_tab"].tolist()]
    u = ca.vertcat(
        *[ca.interpolant(f"u{k}", "linear", grid, s["u_tab"][:, k].tolist())(t) for k in range(3)]
    )
    mass, rhs, y = ca.substitute(
        [m["M"], m["rhs"], m["y"]],
        [m["q"], m["qd"], m["u"], m["p"], m["e"], m["g"]],
        [
            x[: mdl.NQ],
            x[mdl.NQ :],
            u,
            ca.MX(consts["p"]),
            ca.MX(consts["e"]),
            ca.MX(consts["g"]),
        ],
    )
    ode = ca.vertcat(x[mdl.NQ :], ca.solve(mass, rhs))
    y_fn = ca.Function("y", [x], [y])
    t_out = s["t_out"][s["t_out"] <= t_end + 1e-9]
    opts = {"abstol": cm.ATOL, "reltol": cm.RTOL, "max_num_steps": 10_000_000}
    t0 = time.perf_counter()
    integ = ca.integrator("impulse", "cvodes", {"t": t, "x": x, "ode": ode}, 0.0, t_out[1:], opts)
    build = time.perf_counter() - t0
    from ladder_fast.model import sim

    q0 = np.asarray(sim.simulate_static(vehicle, np.array([[THETA, ALPHA0, LENGTH, PAYLOAD]])).q)[0]
    x0 = np.concatenate([q0, np.zeros_like(q0)])
    t0, c0 = time.perf_counter(), time.process_time()
    res = integ(x0=x0)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    xs = np.column_stack([x0, np.asarray(res["xf"])])
    ys = np.asarray(y_fn.map(xs.shape[1])(xs)).T
    st = integ.stats()
    return {
        "t": t_out,
        "y": ys,
        "wall_s": wall,
        "cpu_s": cpu,
        "build_s": build,
        "t_end": float(t_out[-1]),
        "steps": int(st.get("nsteps", -1)),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument(
        "--portion",
        type=float,
        default=T_END,
        metavar="S",
        help="CasADi integrates only the first S s and the time is extrapolated linearly to "
        "20 s (default: the whole test, about 1-2 minutes; S >= 6 covers the excitation and the "
        "contact chatter, and overestimates since the free oscillation after it is cheaper)",
    )
    ap.add_argument("--json", metavar="PATH", help="write the results (default benches/results/)")
    args = ap.parse_args(argv)

    from ladder_fast.model import sim

    info = cm.machine_info()
    print(cm.machine_line(info))
    warn = cm.busy_warning(info)
    if warn:
        print(warn)
    vehicle = sim.load_vehicle(cm.VEHICLE_PATH)
    s = impulse_setup(vehicle)

    rust = rust_run(vehicle, s)
    timing = cm.median_time(lambda: rust_run(vehicle, s), repeats=7)
    t_table = cm.median_time(lambda: impulse_setup(vehicle), repeats=5)
    print(
        f"Rust: 20 s impulse (one-way ladder load tabulated at 2 ms, {len(rust['events'])} contact "
        f"events, {rust['stats']['steps']} steps): {cm.fmt_s(timing['median_s'])} median "
        f"(cpu {cm.fmt_s(timing['median_cpu_s'])}); the exact load table itself "
        f"{cm.fmt_s(t_table['median_s'])}"
    )

    portion = min(max(args.portion, DT_OUT), T_END)
    print(f"CasADi CVODES (MX, if_else contact switch): integrating {portion:g} s ...", flush=True)
    cas = casadi_run(vehicle, s, portion)
    estimate = cas["wall_s"] * T_END / cas["t_end"]
    rust_part = rust_run(vehicle, s, cas["t_end"])
    n = len(cas["t"])
    dy = np.abs(cas["y"] - rust_part["y"][:n])
    span = np.ptp(rust["y"], axis=0)
    agree = {name: float(dy[:, i].max() / span[i]) for i, name in ((8, "phi1"), (0, "FO_RR"))}
    how = "measured" if cas["t_end"] >= T_END - 1e-9 else f"extrapolated from {cas['t_end']:g} s"
    print(
        f"CasADi: {cm.fmt_s(cas['wall_s'])} for {cas['t_end']:g} s ({cas['steps']} steps, build "
        f"{cm.fmt_s(cas['build_s'])}); 20 s {how}: {cm.fmt_s(estimate)}"
    )
    print(
        "agreement over the common span (max |CasADi - Rust| / range): "
        + ", ".join(f"{k} {v:.2e}" for k, v in agree.items())
    )
    ratio = estimate / timing["median_s"]
    cpu_ratio = cas["cpu_s"] * T_END / cas["t_end"] / timing["median_cpu_s"]
    print(
        f"ratio CasADi CVODES / Rust on the 20 s impulse: {ratio:.0f}x wall, {cpu_ratio:.0f}x cpu"
    )
    out = {
        "machine": info,
        "test": {
            "theta_deg": 90.0,
            "alpha0_deg": 45.0,
            "L": LENGTH,
            "payload": PAYLOAD,
            "pulse_s": list(PULSE),
            "t_end": T_END,
            "dt_out": DT_OUT,
        },
        "rust": {**timing, **rust["stats"], **default_tolerances()},
        "rust_table_s": t_table["median_s"],
        "casadi": {k: v for k, v in cas.items() if k not in ("t", "y")},
        "casadi_estimate_20s": estimate,
        "casadi_estimate": how,
        "agreement": agree,
        "ratio": ratio,
        "cpu_ratio": cpu_ratio,
    }
    path = cm.save_result("bench_impulse", out, Path(args.json) if args.json else None)
    print(f"results: {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

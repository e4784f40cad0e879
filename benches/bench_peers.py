"""Peers benchmark (issue 13): the same sweep, each integrator at stated tolerances, one table of
CPU time, work and accuracy against one tight reference, with the ratios to the Rust core."""

from __future__ import annotations

import argparse
import inspect
import os
import time
from pathlib import Path
from typing import Any

# One core for everything (rayon's pool, BLAS): the ratios compare single-threaded work.
os.environ["RAYON_NUM_THREADS"] = "1"
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import common as cm  # noqa: E402
import numpy as np  # noqa: E402

#: Accuracy the comparison asks of every integrator: the largest output deviation from the
#: reference, in sensor sigma (issue 13: 0.15).
MAX_SIGMA = 0.15

#: The peers' tolerances: CVODES' and solve_ivp's usual setting, then tighter.
PEER_TOLERANCES = ((1e-6, 1e-8), (1e-8, 1e-10))


def sigma(vehicle: Any) -> np.ndarray:
    """Sensor noise (1 sigma, N and rad) of the 16 outputs, from the vehicle file."""
    from ladder_fast.io.recording import SensorSettings
    from ladder_fast.io.sensors import noise_levels

    return noise_levels(SensorSettings.from_vehicle(vehicle.sensors))


def rust(vehicle: Any, t_end: float, tol: dict[str, float], repeats: int) -> dict[str, Any]:
    """simulate_dynamic over the sweep's pose history; best CPU and wall time of `repeats`."""
    from ladder_fast.model import sim

    t, poses = cm.pose_history(t_end)
    best_cpu, best_wall, res = np.inf, np.inf, None
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        res = sim.simulate_dynamic(vehicle, t, poses, t_out=t, **tol)
        best_wall = min(best_wall, time.perf_counter() - t0)
        best_cpu = min(best_cpu, time.process_time() - c0)
    assert res is not None
    st = res.stats
    return {
        "cpu_s": best_cpu,
        "wall_s": best_wall,
        "steps": st["steps"],
        "lu": st["lu_decomps"],
        "jac": st["jac_evals"],
        "rhs": st["rhs_evals"],
        "events": len(res.events),
        "y": np.asarray(res.y),
    }


def casadi_sx(vehicle: Any, t_end: float, rtol: float, atol: float) -> dict[str, Any]:
    """CasADi CVODES on the SX model (if_else contact switch in the right-hand side)."""
    import casadi as ca
    import casadi_baseline as cb

    dae, y_fn = cb.build_dae(vehicle, "SX")
    grid = cm.output_times(t_end)
    opts = {"abstol": atol, "reltol": rtol, "max_num_steps": 10_000_000}
    integ = ca.integrator("cvodes_sx", "cvodes", dae, 0.0, grid[1:], opts)
    x0 = cb.initial_state(vehicle)
    t0, c0 = time.perf_counter(), time.process_time()
    out = integ(x0=x0)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    xs = np.column_stack([x0, np.asarray(out["xf"])])
    st = integ.stats()
    return {
        "cpu_s": cpu,
        "wall_s": wall,
        "steps": int(st.get("nsteps", -1)),
        "lu": int(st.get("nlinsetups", -1)),
        "jac": int(st.get("n_call_jacF", -1)),
        "rhs": int(st.get("nfevals", -1)),
        "y": np.asarray(y_fn.map(xs.shape[1])(xs)).T,
    }


def scipy_radau(vehicle: Any, t_end: float, rtol: float, atol: float) -> dict[str, Any]:
    """scipy solve_ivp Radau with the SX right-hand side and its exact Jacobian."""
    import scipy_baseline as sb
    from scipy.integrate import solve_ivp

    f, jac, y_fn = sb.build_functions(vehicle)
    import casadi_baseline as cb

    x0 = cb.initial_state(vehicle)
    grid = cm.output_times(t_end)
    t0, c0 = time.perf_counter(), time.process_time()
    sol = solve_ivp(
        lambda t, x: np.asarray(f(t, x)).ravel(),
        (0.0, t_end),
        x0,
        method="Radau",
        t_eval=grid,
        jac=lambda t, x: np.asarray(jac(t, x)),
        rtol=rtol,
        atol=atol,
    )
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    if not sol.success:
        raise RuntimeError(f"Radau failed at t = {sol.t[-1]:g} s: {sol.message}")
    return {
        "cpu_s": cpu,
        "wall_s": wall,
        "steps": -1,
        "lu": int(sol.nlu),
        "jac": int(sol.njev),
        "rhs": int(sol.nfev),
        "y": np.asarray(y_fn.map(sol.y.shape[1])(sol.y)).T,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument(
        "--portion", type=float, default=60.0, help="simulated seconds of the sweep (default 60)"
    )
    ap.add_argument("--repeats", type=int, default=5, help="repetitions of the Rust runs")
    ap.add_argument("--no-radau", action="store_true", help="skip scipy Radau")
    ap.add_argument("--json", type=Path, help="write the results here (default benches/results/)")
    args = ap.parse_args(argv)

    from ladder_fast.model import sim

    info = cm.machine_info()
    print(cm.machine_line(info))
    if cm.busy_warning(info):
        print(cm.busy_warning(info))
    vehicle = sim.load_vehicle(cm.VEHICLE_PATH)
    t_end = min(args.portion, cm.T_END)
    sig = sigma(vehicle)
    par = inspect.signature(sim.simulate_dynamic).parameters
    default = {"rtol": par["rtol"].default, "atol": par["atol"].default}
    print(f"sweep 0-{t_end:g} s; reference: Rust at rtol 1e-9, atol 1e-12", flush=True)
    ref = rust(vehicle, t_end, {"rtol": 1e-9, "atol": 1e-12}, 1)

    runs: list[tuple[str, str, dict[str, Any]]] = []
    runs.append(
        (
            "Rust Rodas5P (ladder_fast)",
            f"rtol {default['rtol']:g}, atol {default['atol']:g} (defaults), events located",
            rust(vehicle, t_end, default, args.repeats),
        )
    )
    for rtol, atol in PEER_TOLERANCES:
        print(f"CasADi CVODES SX at rtol {rtol:g}, atol {atol:g} ...", flush=True)
        runs.append(
            (
                "CasADi CVODES (SX)",
                f"rtol {rtol:g}, atol {atol:g}, if_else switch",
                casadi_sx(vehicle, t_end, rtol, atol),
            )
        )
    if not args.no_radau:
        for rtol, atol in PEER_TOLERANCES[:1]:
            print(f"scipy Radau at rtol {rtol:g}, atol {atol:g} ...", flush=True)
            runs.append(
                (
                    "scipy Radau",
                    f"rtol {rtol:g}, atol {atol:g}, SX f and J",
                    scipy_radau(vehicle, t_end, rtol, atol),
                )
            )
    base = runs[0][2]["cpu_s"]
    rows = []
    print(
        f"\n{'integrator':28s} {'settings':46s} {'CPU':>9s} {'ratio':>7s} {'steps':>6s} "
        f"{'LU':>6s} {'jac':>6s} {'dev/sigma':>9s} ok"
    )
    for name, how, r in runs:
        dev = float((np.abs(r["y"] - ref["y"]) / sig).max())
        ok = dev <= MAX_SIGMA
        ratio = r["cpu_s"] / base
        print(
            f"{name:28s} {how:46s} {cm.fmt_s(r['cpu_s'])} {ratio:6.1f}x {r['steps']:6d} "
            f"{r['lu']:6d} {r['jac']:6d} {dev:9.3f} {'yes' if ok else 'NO'}"
        )
        rows.append(
            {
                "integrator": name,
                "settings": how,
                "dev_sigma": dev,
                "accurate": ok,
                "ratio_cpu": ratio,
                **{k: v for k, v in r.items() if k != "y"},
            }
        )
    print(
        f"\nCPU time on one core (best of {args.repeats} for Rust, one run for the peers); "
        f"dev: largest output deviation from the reference in sensor sigma (ok <= {MAX_SIGMA}); "
        f"ratio: the integrator's CPU time over the Rust core's. load avg (1 min) at the end "
        f"{os.getloadavg()[0]:.2f}"
    )
    out = {"machine": info, "t_end_s": t_end, "max_sigma": MAX_SIGMA, "rows": rows}
    path = cm.save_result("bench_peers", out, args.json)
    print(f"results: {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

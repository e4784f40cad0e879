"""scipy baseline: the sweep by solve_ivp Radau/BDF on CasADi SX functions built by model.py."""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("RAYON_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import casadi as ca  # noqa: E402
import casadi_baseline as cb  # noqa: E402
import common as cm  # noqa: E402
import numpy as np  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402


def build_functions(vehicle: Any) -> tuple[ca.Function, ca.Function, ca.Function]:
    """f(t, x) = x' and J(t, x) = dx'/dx as CasADi SX Functions (model.py with the vehicle
    constants as numbers, qdd = solve(M, rhs), the contact switch of eq. 22 evaluated inside the
    right-hand side by if_else), and y(x) (16)."""
    dae, y_fn = cb.build_dae(vehicle, "SX")
    t, x, ode = dae["t"], dae["x"], dae["ode"]
    f = ca.Function("f", [t, x], [ode])
    jac = ca.Function("jac_ode", [t, x], [ca.jacobian(ode, x)])
    return f, jac, y_fn


def run_method(
    vehicle: Any,
    method: str,
    t_end: float,
    x0: np.ndarray | None = None,
    fns: tuple[ca.Function, ca.Function, ca.Function] | None = None,
) -> dict[str, Any]:
    """solve_ivp(method) over [0, t_end], outputs every 0.1 s (t_eval); wall time of the call."""
    x0 = cb.initial_state(vehicle) if x0 is None else x0
    t0 = time.perf_counter()
    f, jac, y_fn = fns or build_functions(vehicle)
    t_build = time.perf_counter() - t0

    def fun(t: float, x: np.ndarray) -> np.ndarray:
        return np.asarray(f(t, x)).ravel()

    def jacobian(t: float, x: np.ndarray) -> np.ndarray:
        return np.asarray(jac(t, x))

    grid = cm.output_times(t_end)
    t0, c0 = time.perf_counter(), time.process_time()
    sol = solve_ivp(
        fun,
        (0.0, t_end),
        x0,
        method=method,
        t_eval=grid,
        jac=jacobian,
        rtol=cm.RTOL,
        atol=cm.ATOL,
    )
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    if not sol.success:
        raise RuntimeError(f"solve_ivp {method} failed at t = {sol.t[-1]:g} s: {sol.message}")
    ys = np.asarray(y_fn.map(sol.y.shape[1])(sol.y)).T
    return {
        "method": method,
        "t_end_s": t_end,
        "wall_s": wall,
        "cpu_s": cpu,
        "build_s": t_build,
        "wall_per_sim_s": wall / t_end,
        "stats": {"nfev": int(sol.nfev), "njev": int(sol.njev), "nlu": int(sol.nlu)},
        "t": grid,
        "y": ys,
    }


def run_all(
    vehicle: Any,
    radau_portion: float = 0.0,
    bdf_portion: float = 30.0,
    spacing_deg: float = 5.0,
    log: Any = print,
) -> dict[str, Any]:
    """Radau and BDF over a portion of the sweep (0 = the full sweep), linear extrapolation."""
    x0 = cb.initial_state(vehicle)
    fns = build_functions(vehicle)
    runs: dict[str, Any] = {}
    estimates: dict[str, Any] = {}
    for method, portion in (("Radau", radau_portion), ("BDF", bdf_portion)):
        t_end = cm.T_END if portion <= 0 else min(portion, cm.T_END)
        log(f"  scipy solve_ivp {method}: integrating {t_end:g} s of the sweep ...")
        try:
            r = run_method(vehicle, method, t_end, x0, fns)
        except RuntimeError as err:
            runs[method] = {"method": method, "error": str(err)}
            log(f"    failed: {err}")
            continue
        s = cb.summarize(vehicle, r, spacing_deg)
        runs[method] = s
        log(
            f"    wall {r['wall_s']:.2f} s (cpu {r['cpu_s']:.2f} s; "
            f"{r['wall_per_sim_s']:.3f} s per simulated s), nfev {s['stats']['nfev']}, "
            f"njev {s['stats']['njev']}, "
            f"nlu {s['stats']['nlu']}; worst force vs Rust static "
            f"{s['static_check']['worst_pct']:.3f} % of range"
        )
        estimates[method] = cb.extrapolate(s, None, None)
    return {"runs": runs, "estimates": estimates}


def print_summary(res: dict[str, Any]) -> None:
    """Estimates and agreement with the Rust static path."""
    print("\nscipy solve_ivp full-sweep wall times (one core):")
    for key, est in res["estimates"].items():
        print(f"  {key:6s} {est['estimate_s']:9.1f} s  ({est['method']})")
    print("Agreement with the Rust static path (largest force deviation, % of the force's range):")
    for key, r in res["runs"].items():
        if "static_check" in r:
            c = r["static_check"]
            print(
                f"  {key:6s} {c['worst_pct']:.4f} % ({c['worst_force']} at t = "
                f"{c['worst_time_s']:g} s), {len(c['times_s'])} angles over {r['t_end_s']:g} s"
            )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument(
        "--radau-portion",
        type=float,
        default=0.0,
        help="simulated seconds for Radau (0 = the full 360 s sweep, ~40 s; the default)",
    )
    ap.add_argument(
        "--bdf-portion",
        type=float,
        default=30.0,
        help="simulated seconds for BDF (0 = the full 360 s sweep, ~6 min; default 30)",
    )
    ap.add_argument("--json", type=Path, help="also write the results to this file")
    ap.add_argument("--no-save", action="store_true", help="do not update benches/results/")
    args = ap.parse_args(argv)

    import ladder_fast.model.sim as sim

    info = cm.machine_info()
    print(cm.machine_line(info))
    if cm.busy_warning(info):
        print(cm.busy_warning(info))
    vehicle = sim.load_vehicle(cm.VEHICLE_PATH)
    res = run_all(vehicle, args.radau_portion, args.bdf_portion)
    res["machine"] = info
    res["setup"] = cb.setup_description() | {
        "integrator": "scipy.integrate.solve_ivp, t_eval every 0.1 s, analytic Jacobian (CasADi)",
        "model": "CasADi SX Functions f(t, x), J(t, x) from model.py; qdd = solve(M, rhs) in SX",
    }
    print_summary(res)
    if not args.no_save:
        print(f"saved {cm.save_result('scipy_baseline', res)}")
    if args.json:
        cm.save_result("scipy_baseline", res, args.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

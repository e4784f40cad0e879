"""CasADi baseline: the sweep by CVODES/IDAS as a CasADi user writes it (MX, if_else switch)."""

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

import casadi as ca  # noqa: E402
import common as cm  # noqa: E402
import numpy as np  # noqa: E402


def build_dae(vehicle: Any, sym_name: str = "MX") -> tuple[dict[str, Any], ca.Function]:
    """The sweep's ODE x' = [qd, M(q)^-1 rhs(q, qd, u(t))] with the contact switch of eq. 22
    inside the right-hand side (if_else, s_m = 1 while dz_O,m < 0), built by model.py with
    `sym_name` symbols and the vehicle constants as numbers; and y(x) (16) as a Function."""
    mdl = cm.generator_model()
    consts = cm.model_constants()
    sym = getattr(ca, sym_name)
    m = mdl.build(sym, flags_symbolic=False)
    t = sym.sym("t")
    x = sym.sym("x", mdl.NX)
    fz, mabs = cm.sweep_load_params(vehicle)
    theta = cm.RATE * (cm.T_END / 2 - ca.fabs(t - cm.T_END / 2))
    u = ca.vertcat(fz, mabs * ca.sin(theta), mabs * ca.cos(theta))
    mass, rhs, y = ca.substitute(
        [m["M"], m["rhs"], m["y"]],
        [m["q"], m["qd"], m["u"], m["p"], m["e"], m["g"]],
        [
            x[: mdl.NQ],
            x[mdl.NQ :],
            u,
            sym(consts["p"]),
            sym(consts["e"]),
            sym(consts["g"]),
        ],
    )
    ode = ca.vertcat(x[mdl.NQ :], ca.solve(mass, rhs))
    y_fn = ca.Function("y", [x], [y])
    return {"t": t, "x": x, "ode": ode}, y_fn


def initial_state(vehicle: Any) -> np.ndarray:
    """Static equilibrium at t = 0 (Rust static solver), at rest."""
    import ladder_fast.model.sim as sim

    q0 = np.asarray(sim.simulate_static(vehicle, cm.poses_at(np.array([0.0]))[:, :4]).q)[0]
    return np.concatenate([q0, np.zeros_like(q0)])


def run_integrator(
    vehicle: Any, solver: str, sym_name: str, t_end: float, x0: np.ndarray | None = None
) -> dict[str, Any]:
    """Integrate [0, t_end] with outputs every 0.1 s; wall time of the call F(x0) alone."""
    x0 = initial_state(vehicle) if x0 is None else x0
    t0 = time.perf_counter()
    dae, y_fn = build_dae(vehicle, sym_name)
    grid = cm.output_times(t_end)
    opts = {"abstol": cm.ATOL, "reltol": cm.RTOL, "max_num_steps": 10_000_000}
    integ = ca.integrator(f"{solver}_{sym_name}", solver, dae, 0.0, grid[1:], opts)
    t_build = time.perf_counter() - t0
    # residual of the ODE at x0: the static equilibrium is one of the CasADi equations too
    f0 = ca.Function("f0", [dae["t"], dae["x"]], [dae["ode"]])
    qdd0 = float(np.abs(np.asarray(f0(0.0, x0))).max())
    t0, c0 = time.perf_counter(), time.process_time()
    res = integ(x0=x0)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    xs = np.column_stack([x0, np.asarray(res["xf"])])  # (26, n + 1)
    ys = np.asarray(y_fn.map(xs.shape[1])(xs)).T  # (n + 1, 16)
    st = integ.stats()
    keep = ("nsteps", "nfevals", "n_call_jacF", "nlinsetups", "netfails", "nncfails", "nniters")
    return {
        "solver": solver,
        "symbols": sym_name,
        "t_end_s": t_end,
        "wall_s": wall,
        "cpu_s": cpu,
        "build_s": t_build,
        "wall_per_sim_s": wall / t_end,
        "stats": {k: int(st[k]) for k in keep if k in st},
        "t_wall_rhs_s": float(st.get("t_wall_daeF", float("nan"))),
        "t_wall_jac_s": float(st.get("t_wall_jacF", float("nan"))),
        "max_abs_xdot_at_x0": qdd0,
        "t": grid,
        "y": ys,
    }


def _rows_at(t_grid: np.ndarray, times: np.ndarray) -> np.ndarray:
    return np.searchsorted(t_grid, times - 1e-9)


def summarize(vehicle: Any, run: dict[str, Any], spacing_deg: float) -> dict[str, Any]:
    """JSON-able summary of a run: timings, stats, agreement with the Rust static path, and y at
    the 5-degree angles (for comparisons with later runs)."""
    t, y = run["t"], run["y"]
    tc = cm.check_times(run["t_end_s"], spacing_deg)
    chk = cm.compare_to_static(vehicle, tc, y[_rows_at(t, tc)])
    t5 = cm.check_times(run["t_end_s"], cm.STATIC_STEP_DEG)
    out = {k: v for k, v in run.items() if k not in ("t", "y")}
    out["full_sweep"] = run["t_end_s"] >= cm.T_END - 1e-9
    out["static_check"] = chk
    if out["full_sweep"]:
        out["y_at_5deg"] = {"t": t5.tolist(), "y": y[_rows_at(t, t5)].tolist()}
    return out


def extrapolate(portion: dict[str, Any], sx_full: dict | None, sx_part: dict | None) -> dict:
    """Full-sweep estimate from a portion: linear in simulated time, and (when an SX run of the
    full sweep and of the same portion exists) scaled by the SX full / portion wall-time ratio,
    which carries the uneven difficulty along the sweep (lift-offs) over to the MX run."""
    if portion["full_sweep"]:
        return {
            "estimate_s": portion["wall_s"],
            "cpu_estimate_s": portion["cpu_s"],
            "method": "measured (full sweep)",
        }
    linear = portion["wall_s"] * cm.T_END / portion["t_end_s"]
    out: dict[str, Any] = {
        "estimate_s": linear,
        "cpu_estimate_s": portion["cpu_s"] * cm.T_END / portion["t_end_s"],
        "method": f"linear extrapolation of {portion['t_end_s']:g} s simulated time to 360 s",
        "linear_s": linear,
    }
    if sx_full and sx_part and sx_full["full_sweep"]:
        shape = sx_full["wall_s"] / sx_part["wall_s"]
        steps = sx_full["stats"]["nsteps"] / sx_part["stats"]["nsteps"]
        out["sx_shape_factor"] = shape
        out["sx_shape_s"] = portion["wall_s"] * shape
        out["sx_step_factor"] = steps
        out["sx_steps_s"] = portion["wall_s"] * steps
    return out


def run_all(
    vehicle: Any,
    mx_portion: float = 30.0,
    idas_portion: float = 30.0,
    sx_full: bool = True,
    spacing_deg: float = 15.0,
    log: Any = print,
) -> dict[str, Any]:
    """The CasADi runs of the benchmark; the headline is CVODES on MX (issue 2's baseline)."""
    x0 = initial_state(vehicle)
    mx_t = cm.T_END if mx_portion <= 0 else min(mx_portion, cm.T_END)
    idas_t = cm.T_END if idas_portion <= 0 else min(idas_portion, cm.T_END)
    plan = [("cvodes_mx", "cvodes", "MX", mx_t), ("idas_mx", "idas", "MX", idas_t)]
    if sx_full:
        plan.append(("cvodes_sx_full", "cvodes", "SX", cm.T_END))
        for t_part in sorted({mx_t, idas_t}):
            if t_part < cm.T_END:
                plan.append((f"cvodes_sx_{t_part:g}s", "cvodes", "SX", t_part))
    runs: dict[str, Any] = {}
    raw: dict[str, dict[str, Any]] = {}
    for key, solver, sym_name, t_end in plan:
        log(f"  casadi {solver} {sym_name}: integrating {t_end:g} s of the sweep ...")
        try:
            r = run_integrator(vehicle, solver, sym_name, t_end, x0)
        except RuntimeError as err:  # e.g. a solver that fails on the switch
            runs[key] = {"solver": solver, "symbols": sym_name, "error": str(err)}
            log(f"    failed: {err}")
            continue
        raw[key] = r
        runs[key] = summarize(vehicle, r, spacing_deg)
        st = runs[key]["stats"]
        log(
            f"    wall {r['wall_s']:.2f} s (cpu {r['cpu_s']:.2f} s; {r['wall_per_sim_s']:.3f} s "
            "per simulated s), "
            f"{st.get('nsteps')} steps, {st.get('nfevals')} rhs, {st.get('n_call_jacF')} jac; "
            f"worst force vs Rust static {runs[key]['static_check']['worst_pct']:.3f} % of range"
        )
    # MX vs SX on the common part: the same equations, the same integrator
    if "cvodes_mx" in raw and "cvodes_sx_full" in raw:
        n = len(raw["cvodes_mx"]["t"])
        runs["cvodes_mx"]["vs_sx"] = cm.compare_trajectories(
            vehicle, raw["cvodes_mx"]["y"], raw["cvodes_sx_full"]["y"][:n]
        )
    sxf = runs.get("cvodes_sx_full")
    sxf = sxf if sxf and "wall_s" in sxf else None
    headline: dict[str, Any] = {}
    for key, t_part in (("cvodes_mx", mx_t), ("idas_mx", idas_t)):
        if key in runs and "wall_s" in runs[key]:
            part = runs.get(f"cvodes_sx_{t_part:g}s")
            headline[key] = extrapolate(runs[key], sxf, part if part and "wall_s" in part else None)
    if sxf:
        headline["cvodes_sx"] = extrapolate(sxf, None, None)
    return {"runs": runs, "estimates": headline}


def print_summary(res: dict[str, Any]) -> None:
    """The estimates and the agreement checks."""
    print("\nCasADi full-sweep wall times (one core):")
    for key, est in res["estimates"].items():
        extra = ""
        if "sx_shape_s" in est:
            extra = (
                f"  [cross-checks: x SX full/portion wall ratio -> {est['sx_shape_s']:.0f} s, "
                f"x SX step ratio -> {est['sx_steps_s']:.0f} s]"
            )
        print(f"  {key:10s} {est['estimate_s']:9.1f} s  ({est['method']}){extra}")
    print("Agreement with the Rust static path (largest force deviation, % of the force's range):")
    for key, r in res["runs"].items():
        if "static_check" in r:
            c = r["static_check"]
            print(
                f"  {key:18s} {c['worst_pct']:.4f} % ({c['worst_force']} at t = "
                f"{c['worst_time_s']:g} s), {len(c['times_s'])} angles over {r['t_end_s']:g} s"
            )
        if "vs_sx" in r:
            print(f"  {key} vs cvodes_sx_full: {r['vs_sx']['worst_pct']:.2e} % of range")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument(
        "--mx-portion",
        type=float,
        default=30.0,
        help="simulated seconds of the CVODES MX run (0 = the full 360 s sweep; default 30)",
    )
    ap.add_argument(
        "--idas-portion",
        type=float,
        default=30.0,
        help="simulated seconds of the IDAS MX run (0 = full sweep; default 30)",
    )
    ap.add_argument(
        "--no-sx", action="store_true", help="skip the SX runs (full sweep, ~1 min) and the checks"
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
    res = run_all(vehicle, args.mx_portion, args.idas_portion, not args.no_sx)
    res["machine"] = info
    res["setup"] = setup_description()
    print_summary(res)
    if not args.no_save:
        print(f"saved {cm.save_result('casadi_baseline', res)}")
    if args.json:
        cm.save_result("casadi_baseline", res, args.json)
    return 0


def setup_description() -> dict[str, Any]:
    """What was integrated, for the JSON."""
    return {
        "vehicle": str(cm.VEHICLE_PATH),
        "sweep": "theta 0 -> 2 pi -> 0 at 2 deg/s (360 s), alpha 55 deg, L 29 m, payload 180 kg",
        "start": "Rust static equilibrium at t = 0, qdot = 0",
        "outputs": "every 0.1 s",
        "tolerances": {"reltol": cm.RTOL, "abstol": cm.ATOL},
        "contact": "if_else(dz_O,m < 0, 1, 0) inside the right-hand side (eq. 22), no events",
        "model": "rust/ladder-eom/generator/model.py, constants as numbers; qdd = solve(M, rhs)",
        "alpha_rad": cm.ALPHA,
        "swing_rate_rad_s": cm.RATE,
        "omega_note": f"{math.degrees(cm.RATE):g} deg/s",
    }


if __name__ == "__main__":
    raise SystemExit(main())

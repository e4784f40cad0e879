"""Sweep benchmark of issue 2: Rust dynamic and static paths against CasADi and scipy, ratios."""

from __future__ import annotations

import argparse
import inspect
import os
import sys
import time
from pathlib import Path
from typing import Any

# One core for everything single-threaded (rayon's global pool, BLAS); the batch sets its own.
os.environ["RAYON_NUM_THREADS"] = "1"
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import common as cm  # noqa: E402
import numpy as np  # noqa: E402

TARGETS = {
    "casadi_over_rust_dynamic": (300.0, 1000.0),
    "rust_dynamic_over_static": (20.0, None),
    "batch_2core_over_1core": (1.8, None),
}
N_BATCH = 64


# ---------------------------------------------------------------------------------------------
# Rust


def _field(res: Any, *names: str) -> Any:
    for n in names:
        if isinstance(res, dict) and n in res:
            return res[n]
        if hasattr(res, n):
            return getattr(res, n)
    return None


def rust_dynamic(vehicle: Any, repeats: int, log: Any = print) -> dict[str, Any]:
    """simulate_dynamic over the 360 s pose history (0.1 s grid), one core; median wall time."""
    import ladder_fast.model.sim as sim

    if not hasattr(sim, "simulate_dynamic"):
        return {
            "available": False,
            "note": "ladder_fast.model.sim.simulate_dynamic does not exist yet",
        }
    t, poses = cm.pose_history()
    log(f"  rust simulate_dynamic: {t[-1]:g} s sweep, {len(t)} pose rows, one core ...")
    last: dict[str, Any] = {}

    def call() -> None:
        last["res"] = sim.simulate_dynamic(vehicle, t, poses, t_out=t)

    tm = cm.median_time(call, repeats=repeats, min_total=3.0)
    res = last["res"]
    out: dict[str, Any] = {"available": True, **tm}
    try:
        out["signature"] = str(inspect.signature(sim.simulate_dynamic))
    except (TypeError, ValueError):
        pass
    y = _field(res, "y", "outputs")
    t_res = _field(res, "t", "t_out")
    ev = _field(res, "events", "event_times", "switch_times")
    for key in ("steps", "n_steps", "nsteps", "rejected", "n_rejected", "stats"):
        v = _field(res, key)
        if v is not None:
            out[key] = v if isinstance(v, int | float | str | dict) else str(v)
    if ev is not None:
        try:
            out["n_events"] = int(len(ev))
        except TypeError:
            out["n_events"] = str(ev)
    if y is not None:
        y = np.asarray(y)
        t_res = t if t_res is None else np.asarray(t_res)
        out["y_shape"] = list(y.shape)
        if y.ndim == 2 and y.shape[1] >= 8 and len(t_res) == y.shape[0]:
            t5 = cm.check_times(cm.T_END, cm.STATIC_STEP_DEG)
            rows = np.searchsorted(t_res, t5 - 1e-9)
            if np.allclose(t_res[rows], t5, atol=1e-6):
                out["static_check"] = cm.compare_to_static(vehicle, t5, y[rows])
                out["y_at_5deg"] = {"t": t5.tolist(), "y": y[rows].tolist()}
    log(
        f"    median {cm.fmt_s(tm['median_s']).strip()} over {tm['repeats']} runs"
        + (f", {out['n_events']} events" if "n_events" in out else "")
    )
    return out


def rust_dynamic_recording(vehicle: Any, repeats: int, log: Any = print) -> dict[str, Any]:
    """The user's call on the bundled sweep recording, `simulate_dynamic(v, rec.t, rec.pose)`,
    interleaved with the analytic poses of `rust_dynamic` (same run, same load): the recording
    logs theta to 1e-6 rad, so its linear interpolation kinks at every row."""
    import ladder_fast as lf
    from ladder_fast.model import sim

    rec = lf.read_recording(lf.bundled_recording("alpha_sweep_clean"))
    t_rec, p_rec = np.ascontiguousarray(rec.t), np.asarray(rec.pose)
    t, poses = cm.pose_history()
    log(f"  rust simulate_dynamic(v, rec.t, rec.pose) on {rec.name}, interleaved with analytic ...")
    best = {"recording": np.inf, "analytic": np.inf}
    stats: dict[str, Any] = {}
    for _ in range(max(repeats, 3)):
        for name, (tt, pp) in (("recording", (t_rec, p_rec)), ("analytic", (t, poses))):
            t0 = time.perf_counter()
            r = sim.simulate_dynamic(vehicle, tt, pp)
            best[name] = min(best[name], time.perf_counter() - t0)
            stats[name] = {**r.stats, "n_events": len(r.events)}
    log(
        "    best "
        + ", ".join(
            f"{k} {cm.fmt_s(v).strip()} ({stats[k]['steps']} steps, {stats[k]['lu_decomps']} LU)"
            for k, v in best.items()
        )
    )
    return {k: {"best_s": best[k], **stats[k]} for k in best}


def rust_static(vehicle: Any, repeats: int, log: Any = print) -> dict[str, Any]:
    """simulate_static at 5-degree steps 0 -> 360 -> 0 (145 poses); median wall time."""
    import ladder_fast.model.sim as sim

    poses = cm.static_poses()
    log(f"  rust simulate_static: {len(poses)} poses at {cm.STATIC_STEP_DEG:g} deg ...")
    tm = cm.median_time(lambda: sim.simulate_static(vehicle, poses), repeats, min_total=2.0)
    res = sim.simulate_static(vehicle, poses)
    contact = np.asarray(res.contact)
    switches = int(np.abs(np.diff(contact.astype(int), axis=0)).sum())
    log(f"    median {cm.fmt_s(tm['median_s']).strip()} over {tm['repeats']} runs")
    return {"n_poses": len(poses), "contact_changes_along_path": switches, **tm}


def rust_batch(vehicle: Any, repeats: int, log: Any = print) -> dict[str, Any]:
    """static_outputs_batch: N_BATCH stiffness sets x the 145-pose path, workers = 1 and 2."""
    import ladder_fast.model.sim as sim

    poses = cm.static_poses()
    rng = np.random.default_rng(20261214)
    p_sets = np.tile(vehicle.nominal_p, (N_BATCH, 1))
    scale = rng.uniform(0.8, 1.25, size=p_sets.shape)
    scale[:, 1] = 1.0  # kG is the fixed hard-ground value
    p_sets = p_sets * scale
    out: dict[str, Any] = {"n_sets": N_BATCH, "n_poses": len(poses)}
    for w in (1, 2):
        log(f"  rust static_outputs_batch: {N_BATCH} stiffness sets, workers={w} ...")
        tm = cm.median_time(
            lambda w=w: sim.static_outputs_batch(vehicle, poses, p_sets, workers=w),
            repeats,
            min_total=2.0,
        )
        _, ok, _ = sim.static_outputs_batch(vehicle, poses, p_sets, workers=w)
        tm["throughput_paths_per_s"] = N_BATCH / tm["median_s"]
        tm["all_ok"] = bool(np.all(ok))
        out[f"workers_{w}"] = tm
        log(
            f"    median {cm.fmt_s(tm['median_s']).strip()} over {tm['repeats']} runs, "
            f"{tm['throughput_paths_per_s']:.0f} paths/s"
        )
    out["speedup_2_over_1"] = (
        out["workers_2"]["throughput_paths_per_s"] / out["workers_1"]["throughput_paths_per_s"]
    )
    return out


# ---------------------------------------------------------------------------------------------
# baselines (measured now, or the last stored numbers with --quick)


def baselines(vehicle: Any, args: argparse.Namespace, log: Any = print) -> dict[str, Any]:
    """CasADi and scipy results: run now, or load benches/results/*.json with --quick."""
    out: dict[str, Any] = {}
    if args.quick:
        for name in ("casadi_baseline", "scipy_baseline"):
            r = cm.load_result(name)
            if r is None:
                log(f"  --quick: no benches/results/{name}.json, {name} not shown")
            else:
                r["source"] = f"stored {name}.json, {r['machine']['date'][:16]}"
                log(f"  --quick: {r['source']}")
            out[name] = r
        return out
    import casadi_baseline as cb
    import scipy_baseline as sb

    info = cm.machine_info()
    r = cb.run_all(vehicle, args.casadi_portion, args.idas_portion, not args.no_sx, log=log)
    r |= {"machine": info, "setup": cb.setup_description(), "source": "measured in this run"}
    out["casadi_baseline"] = r
    r = sb.run_all(vehicle, args.radau_portion, args.bdf_portion, log=log)
    r |= {"machine": info, "setup": cb.setup_description(), "source": "measured in this run"}
    out["scipy_baseline"] = r
    if not args.no_save:
        for name in ("casadi_baseline", "scipy_baseline"):
            cm.save_result(name, out[name])
    return out


def _est(base: dict[str, Any] | None, key: str) -> tuple[float | None, float | None, str]:
    if not base or key not in base.get("estimates", {}):
        return None, None, "not run"
    e = base["estimates"][key]
    cpu = e.get("cpu_estimate_s")
    return float(e["estimate_s"]), (None if cpu is None else float(cpu)), e["method"]


# ---------------------------------------------------------------------------------------------
# the table


def _ratio(a: float | None, b: float | None) -> float | None:
    if a is None or b is None or b <= 0:
        return None
    return a / b


def _verdict(r: float | None, target: tuple[float, float | None]) -> str:
    if r is None:
        return "waiting"
    lo, aim = target
    if r < lo:
        return f"MISSED (target >= {lo:g}x)"
    if aim is not None and r < aim:
        return f"met (target >= {lo:g}x, aim {aim:g}x)"
    return f"met (target >= {lo:g}x)" + (f", aim {aim:g}x reached" if aim else "")


def build_table(res: dict[str, Any]) -> dict[str, Any]:
    """Rows (label, seconds, how) and ratios from the measured pieces."""
    dyn = res["rust_dynamic"]
    t_dyn = dyn.get("median_s") if dyn.get("available") else None
    t_st = res["rust_static"]["median_s"]
    cas = res["baselines"].get("casadi_baseline")
    sci = res["baselines"].get("scipy_baseline")
    t_cv, c_cv, how_cv = _est(cas, "cvodes_mx")
    t_id, c_id, how_id = _est(cas, "idas_mx")
    t_sx, c_sx, how_sx = _est(cas, "cvodes_sx")
    t_ra, c_ra, how_ra = _est(sci, "Radau")
    t_bd, c_bd, how_bd = _est(sci, "BDF")
    c_dyn = dyn.get("median_cpu_s") if dyn.get("available") else None
    c_st = res["rust_static"].get("median_cpu_s")
    b = res["rust_batch"]
    src_c = cas.get("source", "") if cas else ""
    src_s = sci.get("source", "") if sci else ""
    w1, w2 = b["workers_1"], b["workers_2"]
    rows = [
        ("Rust dynamic sweep, events, 1 core", t_dyn, c_dyn, _how_rust(dyn)),
        (
            f"Rust static path, {res['rust_static']['n_poses']} poses at 5 deg",
            t_st,
            c_st,
            f"median of {res['rust_static']['repeats']}",
        ),
        ("CasADi CVODES, MX + if_else", t_cv, c_cv, f"{how_cv}; {src_c}"),
        ("CasADi IDAS, MX + if_else", t_id, c_id, f"{how_id}; {src_c}"),
        ("CasADi CVODES, SX + if_else (ref.)", t_sx, c_sx, f"{how_sx}; {src_c}"),
        ("scipy solve_ivp Radau (SX f, J)", t_ra, c_ra, f"{how_ra}; {src_s}"),
        ("scipy solve_ivp BDF (SX f, J)", t_bd, c_bd, f"{how_bd}; {src_s}"),
        (
            f"Rust batch {b['n_sets']} static paths, 1 core",
            w1["median_s"],
            w1.get("median_cpu_s"),
            f"median of {w1['repeats']}; {w1['throughput_paths_per_s']:.0f} paths/s",
        ),
        (
            f"Rust batch {b['n_sets']} static paths, 2 cores",
            w2["median_s"],
            w2.get("median_cpu_s"),
            f"median of {w2['repeats']}; {w2['throughput_paths_per_s']:.0f} paths/s "
            "(cpu: both threads)",
        ),
    ]
    tgt = TARGETS
    ratios = [
        (
            "CasADi CVODES (MX) / Rust dynamic",
            t_cv,
            t_dyn,
            c_cv,
            c_dyn,
            tgt["casadi_over_rust_dynamic"],
        ),
        (
            "Rust dynamic / Rust static (5 deg)",
            t_dyn,
            t_st,
            c_dyn,
            c_st,
            tgt["rust_dynamic_over_static"],
        ),
        ("CasADi CVODES (SX, ref.) / Rust dynamic", t_sx, t_dyn, c_sx, c_dyn, None),
        ("CasADi IDAS (MX) / Rust dynamic", t_id, t_dyn, c_id, c_dyn, None),
        ("scipy Radau / Rust dynamic", t_ra, t_dyn, c_ra, c_dyn, None),
        ("scipy BDF / Rust dynamic", t_bd, t_dyn, c_bd, c_dyn, None),
        ("CasADi CVODES (MX) / Rust static", t_cv, t_st, c_cv, c_st, None),
    ]
    out_ratios = [
        {
            "label": label,
            "ratio": _ratio(a, bb),
            "cpu_ratio": _ratio(ca_, cb_),
            "verdict": _verdict(_ratio(a, bb), target) if target else "for information",
        }
        for label, a, bb, ca_, cb_, target in ratios
    ]
    speedup = b["speedup_2_over_1"]
    out_ratios.insert(
        2,
        {
            "label": "batch throughput 2 cores / 1 core",
            "ratio": speedup,
            "cpu_ratio": None,
            "verdict": _verdict(speedup, tgt["batch_2core_over_1core"]),
        },
    )
    return {
        "rows": [{"label": a, "seconds": s, "cpu_s": c, "how": h} for a, s, c, h in rows],
        "ratios": out_ratios,
    }


def _how_rust(dyn: dict[str, Any]) -> str:
    if not dyn.get("available"):
        return "waiting for ladder_fast.model.sim.simulate_dynamic"
    how = f"median of {dyn['repeats']}"
    if "n_events" in dyn:
        how += f", {dyn['n_events']} events"
    stats = dyn.get("stats")
    if isinstance(stats, dict) and "steps" in stats:
        how += f", {stats['steps']} steps ({stats.get('rejected', '?')} rejected)"
    return how


def print_table(res: dict[str, Any]) -> None:
    """The table of wall times and ratios, and the agreement checks."""
    tab = res["table"]
    print("\n" + cm.machine_line(res["machine"]))
    if cm.busy_warning(res["machine"]):
        print(cm.busy_warning(res["machine"]))
    print(
        "sweep: theta 0 -> 360 -> 0 deg at 2 deg/s (360 s), alpha 55 deg, L 29 m, payload 180 kg, "
        f"outputs every 0.1 s, vehicle {cm.VEHICLE_PATH.name}; rtol {cm.RTOL:g}, atol {cm.ATOL:g} "
        "for CasADi/scipy\n"
    )
    w = max(len(r["label"]) for r in tab["rows"])
    print(f"{'wall time (one sweep)':{w}s}  {'wall':>10s}  {'cpu':>10s}  how")
    for r in tab["rows"]:
        print(
            f"{r['label']:{w}s}  {cm.fmt_s(r['seconds']):>10s}  "
            f"{cm.fmt_s(r.get('cpu_s')):>10s}  {r['how']}"
        )
    print()
    w = max(len(r["label"]) for r in tab["ratios"])
    print(f"{'ratio':{w}s}  {'wall':>10s}  {'cpu':>10s}  verdict (on wall)")
    for r in tab["ratios"]:
        val = "n/a" if r["ratio"] is None else f"{r['ratio']:9.1f}x"
        cpu = "n/a" if r.get("cpu_ratio") is None else f"{r['cpu_ratio']:9.1f}x"
        print(f"{r['label']:{w}s}  {val:>10s}  {cpu:>10s}  {r['verdict']}")
    print("\nagreement (largest force deviation, % of that force's range over the sweep):")
    for label, chk in _checks(res):
        print(f"  {label}: {chk}")


def _checks(res: dict[str, Any]) -> list[tuple[str, str]]:
    out = []
    cas = res["baselines"].get("casadi_baseline") or {}
    for key, r in cas.get("runs", {}).items():
        if "static_check" in r and key in ("cvodes_mx", "idas_mx", "cvodes_sx_full"):
            c = r["static_check"]
            out.append(
                (
                    f"CasADi {key} vs Rust static",
                    f"{c['worst_pct']:.4f} % ({c['worst_force']}), {len(c['times_s'])} angles "
                    f"over {r['t_end_s']:g} s",
                )
            )
    sci = res["baselines"].get("scipy_baseline") or {}
    for key, r in sci.get("runs", {}).items():
        if "static_check" in r:
            c = r["static_check"]
            out.append(
                (
                    f"scipy {key} vs Rust static",
                    f"{c['worst_pct']:.4f} % ({c['worst_force']}), {len(c['times_s'])} angles "
                    f"over {r['t_end_s']:g} s",
                )
            )
    dyn = res["rust_dynamic"]
    if "static_check" in dyn:
        c = dyn["static_check"]
        out.append(
            (
                "Rust dynamic vs Rust static",
                f"{c['worst_pct']:.4f} % ({c['worst_force']}), 145 angles",
            )
        )
    if "vs_casadi_sx" in dyn:
        c = dyn["vs_casadi_sx"]
        text = f"{c['worst_pct']:.4f} % ({c['worst_force']}), 145 angles"
        out.append(("Rust dynamic vs CasADi CVODES SX", text))
    if not dyn.get("available"):
        out.append(("Rust dynamic", "waiting for simulate_dynamic"))
    return out


# ---------------------------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument(
        "--quick",
        action="store_true",
        help="skip the CasADi and scipy runs; reuse benches/results/{casadi,scipy}_baseline.json",
    )
    ap.add_argument("--json", type=Path, help="write all results to this JSON file")
    ap.add_argument("--repeats", type=int, default=7, help="repetitions of the Rust timings")
    ap.add_argument(
        "--casadi-portion",
        type=float,
        default=30.0,
        help="simulated seconds of CasADi CVODES MX, extrapolated (0 = full sweep; default 30)",
    )
    ap.add_argument(
        "--idas-portion", type=float, default=30.0, help="simulated seconds of IDAS MX (default 30)"
    )
    ap.add_argument(
        "--no-sx", action="store_true", help="skip the CasADi SX reference runs (full sweep)"
    )
    ap.add_argument(
        "--radau-portion",
        type=float,
        default=0.0,
        help="simulated seconds of scipy Radau (0 = full sweep, the default)",
    )
    ap.add_argument(
        "--bdf-portion",
        type=float,
        default=20.0,
        help="simulated seconds of scipy BDF, extrapolated (0 = full sweep; default 20)",
    )
    ap.add_argument(
        "--no-save",
        action="store_true",
        help="do not update benches/results/*.json (a --quick run never does)",
    )
    args = ap.parse_args(argv)

    import ladder_fast.model.sim as sim

    t_start = time.perf_counter()
    res: dict[str, Any] = {"machine": cm.machine_info(), "argv": sys.argv[1:]}
    print(cm.machine_line(res["machine"]))
    if cm.busy_warning(res["machine"]):
        print(cm.busy_warning(res["machine"]))
    vehicle = sim.load_vehicle(cm.VEHICLE_PATH)
    res["rust_dynamic"] = rust_dynamic(vehicle, args.repeats)
    res["rust_dynamic_recording"] = rust_dynamic_recording(vehicle, args.repeats)
    res["rust_static"] = rust_static(vehicle, args.repeats)
    res["rust_batch"] = rust_batch(vehicle, args.repeats)
    res["baselines"] = baselines(vehicle, args)
    # the Rust dynamic sweep against CasADi's full SX sweep at the 5-degree angles
    cas = res["baselines"].get("casadi_baseline") or {}
    sx = cas.get("runs", {}).get("cvodes_sx_full", {}).get("y_at_5deg")
    dyn5 = res["rust_dynamic"].get("y_at_5deg")
    if sx and dyn5 and np.allclose(sx["t"], dyn5["t"]):
        res["rust_dynamic"]["vs_casadi_sx"] = cm.compare_trajectories(
            vehicle, np.asarray(dyn5["y"]), np.asarray(sx["y"])
        )
    res["table"] = build_table(res)
    res["total_wall_s"] = time.perf_counter() - t_start
    res["machine"]["loadavg_1min_end"] = os.getloadavg()[0]
    print_table(res)
    print(f"\n(total {res['total_wall_s']:.0f} s)")
    # the baselines' sampled outputs live in their own files; keep this record small
    for base in res["baselines"].values():
        for run in (base or {}).get("runs", {}).values():
            run.pop("y_at_5deg", None)
    if not args.no_save and not args.quick:
        print(f"saved {cm.save_result('bench_sweep', res)}")
    if args.json:
        cm.save_result("bench_sweep", res, args.json)
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

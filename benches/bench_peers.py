"""Peers benchmark (issue 13): the same sweep, each integrator at stated tolerances, one table of
CPU time, work and accuracy against one tight reference, with the ratios to the Rust core.

The peers: CasADi CVODES and IDAS on the SX model, scipy Radau, and the Rust peers of
benches/peers_rs (SUNDIALS CVODE, diffsol BDF / TR-BDF2 / ESDIRK34 on the project's generated
functions with root finding for the contact events), run as a subprocess when built."""

from __future__ import annotations

import argparse
import inspect
import json
import multiprocessing as mp
import os
import resource
import subprocess
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

# One core for everything (rayon's pool, BLAS): the ratios compare single-threaded work.
os.environ["RAYON_NUM_THREADS"] = "1"
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import common as cm  # noqa: E402
import numpy as np  # noqa: E402
from ladder_fast.names import CORNERS  # noqa: E402

#: Accuracy the comparison asks of every integrator: the largest output deviation from the
#: reference, in sensor sigma (issue 13: 0.15).
MAX_SIGMA = 0.15

#: The CasADi and scipy peers' tolerances (rtol, atol on all 26 states, as a CasADi user sets
#: them): their usual setting 1e-6 / 1e-8 and looser ones down to a failing one where it fails,
#: the cheapest accurate one counts.
CASADI_TOLERANCES = {
    "cvodes": ((1e-4, 1e-6), (1e-5, 1e-7), (1e-6, 1e-8)),
    "idas": ((1e-4, 1e-6), (1e-5, 1e-7), (1e-6, 1e-8)),
}
#: (Radau at 1e-5 / 1e-7 had not finished after 30 min CPU on Dec 17: on the undamped CasADi
#: model, see benches/README.md; the budget bounds every run now.)
RADAU_TOLERANCES = ((1e-3, 1e-5), (1e-4, 1e-6), (1e-5, 1e-7), (1e-6, 1e-8))
#: CPU budget (s) of each CasADi and scipy run (`--budget`): a run that exceeds it is stopped
#: and reported as not finished (with the simulated time it reached, where the peer tells).
BUDGET_CPU_S = 1200.0

#: The Rust peers' binary (benches/peers_rs) and how to build it.
PEERS_RS = cm.BENCH_DIR / "peers_rs" / "target" / "release" / "peers_rs"
BUILD_HINT = (
    "the Rust peers (SUNDIALS CVODE, diffsol) are not built: apt-get install libsundials-dev "
    "libclang-dev && (cd benches/peers_rs && cargo build --release)"
)

#: The Rust peers' tolerances (rtol, atol of positions; velocities 1000 atol as in the core):
#: each the cheapest (CPU) of the `--search` grid that meets the criterion on the whole sweep
#: (benches/results/bench_peers_search.json, searched again Dec 18 00:17 on the current core:
#: the SDIRK methods' points moved since Dec 17, their pass or fail near 0.15 sigma is not
#: monotone in the tolerances).
RS_PEERS: dict[str, tuple[float, float]] = {
    "ladder": (1e-3, 1e-7),
    "cvode": (1e-4, 1e-10),
    "cvode_q2": (1e-4, 1e-10),
    "bdf": (1e-6, 1e-10),
    "tr_bdf2": (1e-4, 1e-10),
    "esdirk34": (1e-3, 1e-10),
}
RS_NAMES = {
    "ladder": "Rust Rodas5P (core from Rust)",
    "ladder_portable": "Rust Rodas5P (core, no AVX2)",
    "cvode": "SUNDIALS CVODE (C, sundials-sys)",
    "cvode_q2": "SUNDIALS CVODE, max order 2",
    "bdf": "diffsol BDF",
    "tr_bdf2": "diffsol SDIRK TR-BDF2",
    "esdirk34": "diffsol SDIRK ESDIRK34",
}
RS_HOW = {
    "ladder": "events located, no Python",
    "ladder_portable": "portable compilation, no Python",
    "cvode": "BDF, dense LU, analytic J, CVodeRootInit",
    "cvode_q2": "CVodeSetMaxOrd 2, otherwise as cvode",
    "bdf": "nalgebra dense LU, analytic J, roots",
    "tr_bdf2": "nalgebra dense LU, analytic J, roots",
    "esdirk34": "nalgebra dense LU, analytic J, roots",
}
#: The grid of `--search` (rtol x positions' atol).
SEARCH_RTOL = (1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7)
SEARCH_ATOL = (1e-7, 3e-8, 1e-8, 3e-9, 1e-9, 3e-10, 1e-10)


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
        "event_list": [(e["t"], e["outrigger"], e["kind"]) for e in res.events],
        "y": np.asarray(res.y),
    }


class OutOfBudget(Exception):
    """A peer used up its CPU budget at simulated time `t` (s)."""

    def __init__(self, t: float) -> None:
        super().__init__(f"out of CPU budget at t = {t:g} s")
        self.t = t


def casadi_sx(
    vehicle: Any, t_end: float, rtol: float, atol: float, plugin: str = "cvodes"
) -> dict[str, Any]:
    """CasADi CVODES or IDAS (`plugin`) on the SX model (if_else contact switch in the
    right-hand side), its default settings but the tolerances (and no step limit)."""
    import casadi as ca
    import casadi_baseline as cb

    dae, y_fn = cb.build_dae(vehicle, "SX")
    grid = cm.output_times(t_end)
    opts = {"abstol": atol, "reltol": rtol, "max_num_steps": 10_000_000}
    integ = ca.integrator(f"{plugin}_sx", plugin, dae, 0.0, grid[1:], opts)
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


def scipy_radau(
    vehicle: Any, t_end: float, rtol: float, atol: float, budget_s: float = np.inf
) -> dict[str, Any]:
    """scipy solve_ivp Radau with the SX right-hand side and its exact Jacobian; stopped by
    OutOfBudget (the simulated time reached) after `budget_s` of CPU."""
    import scipy_baseline as sb
    from scipy.integrate import solve_ivp

    f, jac, y_fn = sb.build_functions(vehicle)
    import casadi_baseline as cb

    x0 = cb.initial_state(vehicle)
    grid = cm.output_times(t_end)
    t0, c0 = time.perf_counter(), time.process_time()

    def fun(t: float, x: np.ndarray) -> np.ndarray:
        if time.process_time() - c0 > budget_s:
            raise OutOfBudget(t)
        return np.asarray(f(t, x)).ravel()

    sol = solve_ivp(
        fun,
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


def _child(kind: str, t_end: float, rtol: float, atol: float, budget_s: float) -> dict[str, Any]:
    """One CasADi or scipy run in a fresh process whose CPU limit (RLIMIT_CPU, the process's
    own CPU so far + the budget + 10 s) stops a peer that cannot be stopped from Python."""
    from ladder_fast.model import sim

    os.environ["RAYON_NUM_THREADS"] = "1"
    used = resource.getrusage(resource.RUSAGE_SELF)
    limit = int(used.ru_utime + used.ru_stime + budget_s + 10.0)
    resource.setrlimit(resource.RLIMIT_CPU, (limit, resource.getrlimit(resource.RLIMIT_CPU)[1]))
    vehicle = sim.load_vehicle(cm.VEHICLE_PATH)
    try:
        if kind == "radau":
            return scipy_radau(vehicle, t_end, rtol, atol, budget_s)
        return casadi_sx(vehicle, t_end, rtol, atol, kind)
    except OutOfBudget as e:
        return {"finished": False, "cpu_s": budget_s, "t_reached_s": e.t, "stopped_by": "budget"}


def budgeted(kind: str, t_end: float, rtol: float, atol: float, budget_s: float) -> dict[str, Any]:
    """`_child` in a spawned process: its result, or a not-finished row (finished False,
    cpu_s the budget, t_reached_s when the peer told) when it ran out of CPU."""
    ctx = mp.get_context("spawn")
    with ProcessPoolExecutor(1, mp_context=ctx) as pool:
        try:
            r = pool.submit(_child, kind, t_end, rtol, atol, budget_s).result()
        except BrokenProcessPool:  # killed by SIGXCPU at the CPU limit
            r = {"finished": False, "cpu_s": budget_s, "t_reached_s": None}
            r["stopped_by"] = (
                f"RLIMIT_CPU: the process's CPU before the build + {budget_s:g} + 10 s"
            )
    r.setdefault("finished", True)
    r["loadavg_1min"] = os.getloadavg()[0]
    if not r["finished"]:
        reached = r["t_reached_s"]
        at = f", stopped at t = {reached:.1f} of {t_end:g} s" if reached is not None else ""
        print(f"  did not finish within {budget_s:g} s CPU{at} ({r['stopped_by']})", flush=True)
        r.update(wall_s=None, steps=-1, lu=-1, jac=-1, rhs=-1)
    else:
        print(f"  {cm.fmt_s(r['cpu_s'])} CPU, load {r['loadavg_1min']:.2f}", flush=True)
    return r


def rust_peers(
    t_end: float,
    repeats: int,
    specs: list[str],
    on_result: Callable[[dict[str, Any]], None] | None = None,
) -> list[dict[str, Any]] | None:
    """The Rust peers binary on the sweep, one result per spec `peer:rtol:atol` (None when the
    binary is not built), each handed to `on_result` as it arrives. Events as (t, outrigger,
    kind), y (n, 16)."""
    if not PEERS_RS.is_file():
        print(BUILD_HINT)
        return None
    cmd = [str(PEERS_RS), str(cm.VEHICLE_PATH), f"{t_end:g}", str(repeats), *specs]
    out = []
    with subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True) as proc:
        assert proc.stdout is not None
        for line in proc.stdout:
            out.append(_peer_result(json.loads(line)))
            if on_result is not None:
                on_result(out[-1])
    if proc.returncode != 0:
        raise RuntimeError(f"{PEERS_RS.name} exited with {proc.returncode}")
    return out


def _peer_result(r: dict[str, Any]) -> dict[str, Any]:
    """One JSON line of the peers binary, with y as an array and events as (t, corner, kind)."""
    if r["ok"]:
        r["y"] = np.asarray(r["y"])
        r["event_list"] = [
            (t, CORNERS[m], "liftoff" if lift else "touchdown") for t, m, lift in r["events"]
        ]
        r.update({k: r["stats"].get(k, -1) for k in ("steps", "lu", "jac", "rhs")})
        r["events"] = len(r["event_list"])
    return r


def event_check(ref: list[tuple], ev: list[tuple] | None) -> dict[str, Any]:
    """Same contact events in the same order as the reference (outrigger and kind), and the
    largest time difference between matching events (s)."""
    if ev is None:
        return {"located": False, "same": None, "n": None, "max_dt_s": None}
    same = [e[1:] for e in ev] == [e[1:] for e in ref]
    dt = max((abs(a[0] - b[0]) for a, b in zip(ev, ref, strict=False)), default=0.0)
    return {"located": True, "same": same, "n": len(ev), "max_dt_s": dt if same else None}


def accuracy(r: dict[str, Any], ref: dict[str, Any], sig: np.ndarray) -> dict[str, Any]:
    """Largest output deviation from the reference (sensor sigma) and the event check."""
    dev = float((np.abs(r["y"] - ref["y"]) / sig).max())
    ev = event_check(ref["event_list"], r.get("event_list"))
    ok = dev <= MAX_SIGMA and ev["same"] is not False
    return {"dev_sigma": dev, "event_check": ev, "accurate": ok}


def search(t_end: float, ref: dict[str, Any], sig: np.ndarray, peers: list[str]) -> int:
    """The tolerance grid for the Rust peers: per peer the cheapest run that meets the
    criterion; saved to benches/results/bench_peers_search.json."""
    specs = [f"{p}:{r:g}:{a:g}" for p in peers for r in SEARCH_RTOL for a in SEARCH_ATOL]
    rows: list[dict[str, Any]] = []
    best: dict[str, dict[str, Any]] = {}

    def one(r: dict[str, Any]) -> None:
        peer = r["peer"]
        row: dict[str, Any] = {"peer": peer, "rtol": r["rtol"], "atol": r["atol"]}
        if r["ok"]:
            row.update(accuracy(r, ref, sig), cpu_s=r["cpu_s"], steps=r["steps"], lu=r["lu"])
            if row["accurate"] and (peer not in best or r["cpu_s"] < best[peer]["cpu_s"]):
                best[peer] = row
        else:
            row.update(accurate=False, error=r["error"][:200])
        ev = row.get("event_check", {})
        print(
            f"{peer:9s} rtol {r['rtol']:7.0e} atol {r['atol']:7.0e} "
            + (
                f"{cm.fmt_s(row['cpu_s'])} steps {row['steps']:7d} dev {row['dev_sigma']:8.3f} "
                f"events {'same' if ev.get('same') else 'DIFFER'} "
                f"{'ok' if row['accurate'] else '--'}"
                if r["ok"]
                else f"failed: {row['error']}"
            ),
            flush=True,
        )
        rows.append(row)

    if rust_peers(t_end, 1, specs, one) is None:
        return 1
    for peer, b in best.items():
        print(f"cheapest accurate {peer}: rtol {b['rtol']:g}, atol {b['atol']:g}")
    # the other peers' rows of an earlier search stay (a search of some peers adds to it)
    old = cm.load_result("bench_peers_search") or {}
    rows = [r for r in old.get("rows", []) if r["peer"] not in peers] + rows
    best = {**{k: v for k, v in old.get("best", {}).items() if k not in peers}, **best}
    out = {"machine": cm.machine_info(), "t_end_s": t_end, "rows": rows, "best": best}
    print(f"results: {cm.save_result('bench_peers_search', out)}")
    return 0


def ahead(
    rows: list[dict[str, Any]], cheapest: dict[str, dict[str, Any]], base: float, core: float
) -> dict[str, Any]:
    """Is the core ahead of every peer at the same accuracy (each peer's cheapest accurate run;
    a peer with none counts as behind only when a run of it did not finish within the budget),
    at its defaults (`base` CPU s) and at its cheapest accurate setting (`core`); and issue
    13's targets: the sweep at most 40 ms, CasADi CVODES-SX at least 1000x the core's time."""
    peers = [n for n in dict.fromkeys(r["integrator"] for r in rows) if "Rodas5P" not in n]
    out: dict[str, Any] = {"core_defaults_cpu_s": base, "core_cheapest_cpu_s": core, "peers": {}}
    lines = ["", "the core against each peer at the same accuracy (peer CPU / core CPU):"]
    for name in peers:
        c = cheapest.get(name)
        dnf = [r for r in rows if r["integrator"] == name and not r["finished"]]
        if c:
            v = {"vs_defaults": c["cpu_s"] / base, "vs_cheapest": c["cpu_s"] / core}
            text = f"{v['vs_defaults']:8.1f}x {v['vs_cheapest']:8.1f}x"
        elif dnf:
            b = min(r["budget_cpu_s"] for r in dnf)
            v = {"vs_defaults_at_least": b / base, "vs_cheapest_at_least": b / core}
            text = f"> {b / base:6.0f}x > {b / core:6.0f}x (did not finish within {b:g} s CPU)"
        else:
            v = {}
            text = "no accurate run: no comparison at the same accuracy"
        out["peers"][name] = v
        lines.append(f"  {name:34s} {text}")
    for key, label in (("defaults", "its defaults"), ("cheapest", "its cheapest accurate")):
        ratios = [
            r for v in out["peers"].values() for k, r in v.items() if k.startswith(f"vs_{key}")
        ]
        ok = len(ratios) == len(peers) and all(r > 1.0 for r in ratios)
        out[f"ahead_at_{key}"] = ok
        lines.append(
            f"core at {label}: {'AHEAD of every peer' if ok else 'NOT ahead of every peer'}"
            + (f" (smallest ratio {min(ratios):.2f}x)" if ratios else "")
        )
    cv = out["peers"].get("CasADi CVODES (SX)", {})
    cv_ratio = cv.get("vs_defaults", cv.get("vs_defaults_at_least"))
    out["target_sweep_40ms_met"] = base <= 0.040
    out["target_cvodes_1000x_met"] = cv_ratio is not None and cv_ratio >= 1000.0
    lines.append(
        f"issue 13 targets: sweep {cm.fmt_s(base).strip()} CPU at the defaults "
        f"({cm.fmt_s(core).strip()} at the cheapest accurate setting), target <= 40 ms: "
        f"{'met' if out['target_sweep_40ms_met'] else 'NOT met'}; CasADi CVODES-SX "
        + (
            f"{cv_ratio:.0f}x the core at its defaults ({cv.get('vs_cheapest', 0):.0f}x its "
            f"cheapest), target >= 1000x: {'met' if out['target_cvodes_1000x_met'] else 'NOT met'}"
            if cv_ratio is not None
            else "not compared"
        )
    )
    out["lines"] = lines
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument(
        "--portion",
        type=float,
        default=cm.T_END,
        help="simulated seconds of the sweep (default 360)",
    )
    ap.add_argument(
        "--budget",
        type=float,
        default=BUDGET_CPU_S,
        help=f"CPU seconds allowed to each CasADi and scipy run (default {BUDGET_CPU_S:g})",
    )
    ap.add_argument("--repeats", type=int, default=5, help="repetitions of the Rust runs")
    ap.add_argument("--no-radau", action="store_true", help="skip scipy Radau")
    ap.add_argument("--no-casadi", action="store_true", help="skip CasADi CVODES and IDAS")
    ap.add_argument(
        "--search",
        nargs="*",
        metavar="PEER",
        help="only the tolerance grid (default: every peer of RS_PEERS)",
    )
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
    if args.search is not None:
        return search(t_end, ref, sig, args.search or list(RS_PEERS))

    runs: list[tuple[str, str, dict[str, Any]]] = []
    cheap = {"rtol": RS_PEERS["ladder"][0], "atol": RS_PEERS["ladder"][1]}
    for tol, what in ((default, " (defaults)"), (cheap, "")):
        print(f"the core from Python at rtol {tol['rtol']:g}, atol {tol['atol']:g} ...", flush=True)
        r = rust(vehicle, t_end, tol, args.repeats)
        r["loadavg_1min"] = os.getloadavg()[0]
        how = f"rtol {tol['rtol']:g}, atol {tol['atol']:g}{what}, events located"
        runs.append(("Rust Rodas5P (ladder_fast)", how, r))
    # the core from Rust at its defaults with and without the AVX2 compilation, then the peers
    specs = [f"{c}:{default['rtol']:g}:{default['atol']:g}" for c in ("ladder", "ladder_portable")]
    specs += [f"{p}:{r:g}:{a:g}" for p, (r, a) in RS_PEERS.items()]
    print(f"Rust peers: {' '.join(specs)} (best of {args.repeats}) ...", flush=True)

    def rs_done(r: dict[str, Any]) -> None:
        r["loadavg_1min"] = os.getloadavg()[0]

    for spec, r in zip(specs, rust_peers(t_end, args.repeats, specs, rs_done) or [], strict=False):
        peer = spec.split(":")[0]
        if not r["ok"]:
            print(f"{RS_NAMES[peer]} failed: {r['error']}")
            continue
        how = f"rtol {r['rtol']:g}, atol {r['atol']:g}, {RS_HOW[peer]}"
        runs.append((RS_NAMES[peer], how, r))
    py_runs: list[tuple[str, str, str, float, float]] = []
    if not args.no_casadi:
        for plugin, tols in CASADI_TOLERANCES.items():
            for rtol, atol in tols:
                name = f"CasADi {plugin.upper()} (SX)"
                py_runs.append((plugin, name, "if_else switch", rtol, atol))
    if not args.no_radau:
        for rtol, atol in RADAU_TOLERANCES:
            py_runs.append(("radau", "scipy Radau", "SX f and J", rtol, atol))
    for kind, name, what, rtol, atol in py_runs:
        print(
            f"{name} at rtol {rtol:g}, atol {atol:g} (budget {args.budget:g} s CPU) ...",
            flush=True,
        )
        runs.append(
            (
                name,
                f"rtol {rtol:g}, atol {atol:g}, {what}",
                budgeted(kind, t_end, rtol, atol, args.budget),
            )
        )
    base = runs[0][2]["cpu_s"]
    rows = []
    print(
        f"\n{'integrator':34s} {'settings':52s} {'CPU':>10s} {'ratio':>7s} {'steps':>7s} "
        f"{'LU':>6s} {'jac':>6s} {'dev/sigma':>9s} {'events':>7s} ok"
    )
    for name, how, r in runs:
        ratio = r["cpu_s"] / base
        keep = ("cpu_s", "wall_s", "steps", "lu", "jac", "rhs", "events", "stats", "loadavg_1min")
        row = {"integrator": name, "settings": how, "finished": r.get("finished", True)}
        if not row["finished"]:
            reached = r["t_reached_s"]
            at = f", at t = {reached:.1f} s" if reached is not None else ""
            print(
                f"{name:34s} {how:52s} {cm.fmt_s(r['cpu_s'])} >{ratio:5.0f}x "
                f"did not finish within {r['cpu_s']:g} s CPU{at}"
            )
            row.update(
                accurate=False,
                t_reached_s=reached,
                budget_cpu_s=r["cpu_s"],
                stopped_by=r["stopped_by"],
            )
        else:
            acc = accuracy(r, ref, sig)
            ev = acc["event_check"]
            evs = "n/a" if not ev["located"] else ("same" if ev["same"] else "DIFFER")
            print(
                f"{name:34s} {how:52s} {cm.fmt_s(r['cpu_s'])} {ratio:6.1f}x {r['steps']:7d} "
                f"{r['lu']:6d} {r['jac']:6d} {acc['dev_sigma']:9.3f} {evs:>7s} "
                f"{'yes' if acc['accurate'] else 'NO'}"
            )
            row.update(acc)
        row.update(ratio_cpu=ratio, **{k: r[k] for k in keep if k in r})
        rows.append(row)
    loads = [info["loadavg_1min"], *(r["loadavg_1min"] for r in rows if "loadavg_1min" in r)]
    loads.append(os.getloadavg()[0])
    print("\ncheapest accurate run of each integrator:")
    cheapest: dict[str, dict[str, Any]] = {}
    for row in rows:
        c = cheapest.get(row["integrator"])
        if row["accurate"] and (c is None or row["cpu_s"] < c["cpu_s"]):
            cheapest[row["integrator"]] = row
    # the core's own cheapest accurate run on this sweep: the like-for-like ratio
    core = min(
        (c["cpu_s"] for n, c in cheapest.items() if n.startswith("Rust Rodas5P")), default=base
    )
    print(
        f"  (ratios over the core at its defaults, and over its cheapest accurate {cm.fmt_s(core)})"
    )
    for name in dict.fromkeys(r["integrator"] for r in rows):
        c = cheapest.get(name)
        if c:
            c["ratio_cpu_vs_core_cheapest"] = c["cpu_s"] / core
        print(
            f"  {name:34s} "
            + (
                f"{c['settings']:52s} {cm.fmt_s(c['cpu_s'])} {c['ratio_cpu']:7.1f}x "
                f"{c['ratio_cpu_vs_core_cheapest']:7.1f}x"
                if c
                else "none accurate"
                + "".join(
                    f" ({r['settings'].split(',')[0]}...: did not finish within "
                    f"{r['budget_cpu_s']:g} s CPU)"
                    for r in rows
                    if r["integrator"] == name and not r["finished"]
                )
            )
        )
    verdict = ahead(rows, cheapest, base, core)
    for line in verdict["lines"]:
        print(line)
    print(
        f"\nCPU time on one core (best of {args.repeats} for the Rust core and the Rust peers, "
        f"one run for CasADi and scipy); dev: largest output deviation from the reference in "
        f"sensor sigma (ok <= {MAX_SIGMA}); events: the same contact events in the same order as "
        f"the reference ({ref['events']}; n/a: the switch is inside the right-hand side, no "
        f"events located); ratio: CPU time over the Rust core's. load avg (1 min) at the end "
        f"{os.getloadavg()[0]:.2f} (during the run {min(loads):.2f}-{max(loads):.2f})"
    )
    out = {
        "machine": info,
        "t_end_s": t_end,
        "max_sigma": MAX_SIGMA,
        "reference_events": ref["event_list"],
        "loadavg_end": os.getloadavg()[0],
        "loadavg_range": [min(loads), max(loads)],
        "budget_cpu_s": args.budget,
        "verdict": {k: v for k, v in verdict.items() if k != "lines"},
        "rows": rows,
        "cheapest_accurate": {
            k: {
                "settings": v["settings"],
                "cpu_s": v["cpu_s"],
                "ratio": v["ratio_cpu"],
                "ratio_vs_core_cheapest": v["ratio_cpu_vs_core_cheapest"],
            }
            for k, v in cheapest.items()
        },
    }
    path = cm.save_result("bench_peers", out, args.json)
    print(f"results: {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

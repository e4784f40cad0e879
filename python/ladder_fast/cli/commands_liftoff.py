"""The `liftoff` and `montecarlo` subcommands of `ladder-fast` (INTERFACE.md)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..io.io_safe import read_json
from ..io.vehicles import find_vehicle
from ..names import CORNERS, PARAM_NAMES
from .framework import (
    Command,
    Context,
    InputError,
    check_payload_holds,
    import_sim,
    load_params_file,
    load_recording_arg,
    load_vehicle,
    params_vector,
    parse_angle_list,
    vehicle_for_recordings,
)

if TYPE_CHECKING:
    pass

__all__ = [
    "LIFTOFF",
    "MONTECARLO",
    "SPREAD_HELP",
    "parse_length_list",
]

#: The --spread file's keys (parsed by montecarlo.parse_spread).
SPREAD_HELP = """\
spread spec (JSON object; every key optional, at least one):
  "stiffness": {NAME: X}   X = relative std (of ln p), {"rel_std": X} or {"ci95": [low, high]};
                           names kL kG kT1 kT2 kT3 kB1 kB2 kB3 kWR kWF; others keep their spread
  "stiffness_from_params": true|false   take the --params file's intervals (default true)
  "payload_kg": X          X = std (kg) or {"normal": std} or {"uniform": half_width}
  "ground_height_m": X     the same for every plate, or {"RR": X, "RL": X, "FR": X, "FL": X}
  "theta_deg": X           swing angle jitter (deg)
e.g. {"stiffness": {"kWF": 0.1}, "payload_kg": {"uniform": 30}, "ground_height_m": 0.002}"""


# ---------------------------------------------------------------------------------------------
# liftoff

_LIFTOFF_DESCRIPTION = """\
Critical moment and critical ladder length of lift-off ramps (the paper's sec. 4, Tables 1
and 2, Fig. 9): the ladder extends at constant swing angle, elevation and payload until the
outrigger opposite the ladder lifts off.

Measured: the force of the outrigger that unloads (scale reading minus the plate weight; the
scale never reads 0, the plate stays on it) over the moment Mabs of the logged pose; a line is
fitted to its decreasing segment and its zero crossing is M_crit,meas; L_crit,meas is the
logged length at that moment.
Simulated: the event of the static path (the Rust core continues the static equilibrium in L
and locates the contact event exactly by Newton on the augmented system), nothing sampled.
Errors: eq. 49 err_rel = (M_sim - M_meas) / M_meas, eq. 50 err_L = L_sim - L_meas.
Stiffness: the vehicle file's nominal values, or --params P.json (identify's JSON).
"""

_LIFTOFF_EPILOG = """\
examples:
  ladder-fast identify alpha_sweep_clean --json p.json
  ladder-fast liftoff ../shared/recordings/alpha_liftoff_*.json --params p.json --plots figs
  ladder-fast liftoff alpha_liftoff_p120 --json -

JSON keys: command, version, vehicle, wall_s, rows (one per recording: recording, theta_deg,
outrigger, M_crit_meas, M_crit_sim (N m), err_rel (fraction, eq. 49), L_crit_meas, L_crit_sim
(m), err_L (m, eq. 50), alpha_deg, payload, outrigger_sim, status_sim, M_crit_meas_std,
fit_points, fit_slope, notes), params, params_file, plots.
"""


def _add_liftoff_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "recordings",
        nargs="+",
        metavar="RECORDING",
        help="lift-off ramps: NAME.csv, NAME.csv.gz or NAME.json, or bundled names",
    )
    p.add_argument("--params", metavar="P.json", help="stiffness (default: nominal)")


def _run_liftoff(ctx: Context) -> dict[str, Any]:
    from ..liftoff.liftoff import compare_liftoff, format_tables, plot_liftoff

    args = ctx.args
    recs = [load_recording_arg(r) for r in args.recordings]
    overrides = load_params_file(args.params) if args.params else {}
    vehicle, vehicle_path = vehicle_for_recordings(ctx, recs)
    p = params_vector(vehicle, overrides)
    rows = []
    with ctx.progress(total=len(recs), desc="liftoff", unit="ramp") as bar:
        for rec in recs:
            bar.stage(rec.name)
            rows.append(compare_liftoff(rec, vehicle, p))
            bar.update()
    plots: list[Path] = []
    if args.plots:
        name = recs[0].name if len(recs) == 1 else "liftoff"
        plots.append(plot_liftoff(rows, recs, vehicle, Path(args.plots) / f"{name}_fig9.png", p))
    ctx.say(
        f"liftoff: {len(recs)} ramp(s) on vehicle {vehicle.name} ({vehicle_path}), "
        + (f"params from {args.params}" if args.params else "nominal stiffness")
    )
    ctx.say(format_tables(rows))
    for path in plots:
        ctx.say(f"plot: {path}")
    return {
        "vehicle": vehicle.name,
        "vehicle_file": str(vehicle_path),
        "rows": [r.row() for r in rows],
        "params": dict(zip(PARAM_NAMES, p.tolist(), strict=True)),
        "params_file": args.params,
        "plots": [str(x) for x in plots],
    }


LIFTOFF = Command(
    name="liftoff",
    help="critical moment and length of lift-off ramps, measured vs simulated",
    description=_LIFTOFF_DESCRIPTION,
    epilog=_LIFTOFF_EPILOG,
    add_arguments=_add_liftoff_arguments,
    run=_run_liftoff,
)


# ---------------------------------------------------------------------------------------------
# montecarlo

_MONTECARLO_DESCRIPTION = """\
Monte Carlo robustness of the critical ladder length: N samples of the uncertain inputs -
stiffness (log-normal: from the --params file's identification intervals, or --spread, else
5 %), cage payload, ground height under each outrigger plate, swing-angle jitter - each
evaluated at every swing angle of --theta-deg with the Rust event search (the same draws at
every angle). Output per angle: quantiles of L_crit, P(lift-off at or below given lengths),
which outrigger lifts, and a first-order global sensitivity index per input (share of the
variance of L_crit explained by that input alone, estimated from the same samples).

Runs on all local cores through the Rust batch, in chunks; statistics are streamed (memory
flat in N: a 1 mm histogram with exact per-bin extremes for the quantiles, counts, per-bin sums
for the sensitivity). --scheduler ADDRESS sends the chunks to a Dask cluster instead. The
result depends only on --seed (not on --workers, chunking or the cluster).
"""

_MONTECARLO_EPILOG = """\
examples:
  ladder-fast montecarlo --vehicle alpha --samples 10000 --theta-deg 90,120,150,180 --payload 270
  ladder-fast montecarlo --vehicle alpha --samples 2000 --theta-deg 0:360:15 --params p.json \\
      --spread spread.json --plots figs --json mc.json --seed 1
  ladder-fast montecarlo --vehicle alpha --samples 1000000 --theta-deg 120 \\
      --scheduler tcp://10.0.0.5:8786

--theta-deg: a list (90,120,150) or START:STOP:STEP (STOP excluded). Defaults: --alpha-deg 45,
--payload 0 kg, --lengths four lengths over the upper ladder range.

{spread_help}

JSON keys: command, version, vehicle, wall_s, samples, per_theta (list of {{theta_deg,
L_crit_quantiles {{"0.05", "0.5", "0.95"}} (m; null = beyond length_max: no lift-off),
p_liftoff {{length: probability}}, L_crit_nominal, p_no_liftoff, p_unloaded_at_start,
outrigger_share, failed, sensitivity}}), sensitivity (per input: first-order index, mean over the
angles), samples_per_s, evaluations_per_s, seed, spread, p, theta_deg, alpha_deg, payload,
length_range, chunks, block_size, sensitivity_method, quantile_method, failures, plots.
"""


def parse_length_list(text: str) -> list[float]:
    """--lengths '20,24,28' -> metres."""
    try:
        values = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise InputError(
            f"--lengths {text!r}: expected a list of lengths in m, e.g. 20,24,28"
        ) from None
    if not values or not all(math.isfinite(v) and v > 0 for v in values):
        raise InputError(f"--lengths {text!r}: expected positive lengths in m, e.g. 20,24,28")
    return values


def _add_montecarlo_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--samples", type=int, required=True, metavar="N", help="samples per angle")
    p.add_argument(
        "--theta-deg",
        required=True,
        metavar="LIST",
        help="swing angles (deg): 90,120,150 or START:STOP:STEP",
    )
    p.add_argument("--alpha-deg", type=float, default=45.0, metavar="A", help="elevation (45)")
    p.add_argument("--payload", type=float, default=0.0, metavar="KG", help="cage payload (0)")
    p.add_argument(
        "--params",
        metavar="P.json",
        help="median stiffness (identify's JSON; its ci95/std_rel give the stiffness spread)",
    )
    p.add_argument("--spread", metavar="SPEC.json", help="input distributions (see below)")
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run the chunks on a Dask cluster (distributed.Client(ADDRESS))",
    )
    p.add_argument(
        "--scheduler-timeout",
        type=float,
        default=10.0,
        metavar="S",
        help="seconds to wait for the Dask scheduler (default 10)",
    )
    p.add_argument(
        "--lengths", metavar="LIST", help="lengths (m) for P(lift-off), e.g. 20,24,28,32"
    )
    p.add_argument(
        "--chunk",
        type=int,
        metavar="N",
        help="samples per chunk (rounded to whole blocks of 1024; default 4096, 2048 on Dask)",
    )


def _run_montecarlo(ctx: Context) -> dict[str, Any]:
    from ..liftoff.montecarlo import plot_outreach, run_montecarlo, study_spread

    args = ctx.args
    if not args.vehicle:
        raise InputError("montecarlo needs --vehicle PATH (or a bundled name: alpha)")
    if args.samples < 1:
        raise InputError(f"--samples {args.samples}: must be at least 1")
    if args.chunk is not None and args.chunk < 1:
        raise InputError(f"--chunk {args.chunk}: must be at least 1")
    thetas = parse_angle_list(args.theta_deg)
    if not (math.isfinite(args.alpha_deg) and -90.0 <= args.alpha_deg <= 90.0):
        raise InputError(f"--alpha-deg {args.alpha_deg:g}: must be within -90..90 deg")
    if not (math.isfinite(args.payload) and args.payload >= 0):
        raise InputError(f"--payload {args.payload:g}: must be >= 0 kg")
    vehicle_path = find_vehicle(args.vehicle)
    sim = import_sim()
    vehicle = load_vehicle(sim, vehicle_path)
    overrides = load_params_file(args.params) if args.params else {}
    params_obj = read_json(args.params) if args.params else None
    p = params_vector(vehicle, overrides)
    check_payload_holds(sim, vehicle, vehicle_path, thetas, args.alpha_deg, args.payload, p)
    spread = study_spread(args.spread, params_obj, str(args.params))
    lengths = parse_length_list(args.lengths) if args.lengths else None
    block = 1024
    chunk_blocks = None if args.chunk is None else max(1, round(args.chunk / block))
    executor = None
    client = None
    if args.scheduler:
        try:
            from distributed import Client
        except ImportError:
            raise InputError(
                f"--scheduler {args.scheduler}: needs dask[distributed], which is not installed: "
                "pip install 'dask[distributed]' (or 'ladder_fast[dask]')"
            ) from None
        try:
            client = Client(args.scheduler, timeout=f"{max(args.scheduler_timeout, 0.1)}s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise InputError(f"--scheduler {args.scheduler}: cannot connect ({exc})") from None
        executor = client
    seed = args.seed if args.seed is not None else int(ctx.rng.integers(2**62))
    try:
        with ctx.progress(total=args.samples, desc="montecarlo", unit="sample") as bar:
            last = [0]

            def progress(done: int, total: int) -> None:
                bar.update(done - last[0])
                last[0] = done

            result = run_montecarlo(
                vehicle,
                thetas,
                args.samples,
                alpha_deg=args.alpha_deg,
                payload=args.payload,
                p=p,
                spread=spread,
                seed=seed,
                lengths=lengths,
                executor=executor,
                workers=args.workers,
                block_size=block,
                chunk_blocks=chunk_blocks,
                progress=progress,
            )
    finally:
        if client is not None:
            client.close()
    plots: list[Path] = []
    if args.plots:
        plots.append(plot_outreach(result, Path(args.plots) / "montecarlo_outreach.png"))
    ctx.say(
        f"montecarlo: vehicle {vehicle.name} ({vehicle_path}), {args.samples} samples x "
        f"{len(thetas)} angle(s), alpha {args.alpha_deg:g} deg, payload {args.payload:g} kg, "
        f"seed {result.seed}" + (f", on {args.scheduler}" if args.scheduler else "")
    )
    sp = spread.to_json()

    def dist(d: dict[str, Any], unit: str) -> str:
        kind, x = next(iter(d.items()))
        return "fixed" if not x else f"{kind} {'sd' if kind == 'normal' else '+-'} {x:g} {unit}"

    grounds = {dist(sp["ground_height_m"][c], "m") for c in CORNERS}
    ground = (
        grounds.pop()
        if len(grounds) == 1
        else ", ".join(f"{c} {dist(sp['ground_height_m'][c], 'm')}" for c in CORNERS)
    )
    ctx.say(
        "spread: stiffness "
        + (", ".join(f"{k} {v:.2%}" for k, v in sp["stiffness_rel_std"].items()) or "fixed")
        + f" ({sp['sources'].get('stiffness', '')}); payload {dist(sp['payload_kg'], 'kg')}; "
        f"ground height {ground}; theta {dist(sp['theta_deg'], 'deg')}"
    )
    ctx.say(result.table())
    ranked = sorted(
        ((k, v) for k, v in result.sensitivity.items() if v is not None), key=lambda kv: -kv[1]
    )
    if ranked:
        ctx.say(
            "sensitivity (first-order index, mean over the angles): "
            + ", ".join(f"{k} {v:.3f}" for k, v in ranked)
        )
    else:
        ctx.say("sensitivity: L_crit does not vary (no spread)")
    ctx.say(
        f"{result.samples_per_s:,.0f} samples/s ({result.evaluations_per_s:,.0f} lift-off "
        f"evaluations/s) in {result.chunks} chunk(s)"
    )
    for note in result.failures:
        ctx.say(f"warning: a sample failed: {note}")
    for path in plots:
        ctx.say(f"plot: {path}")
    out = result.to_json()
    out.update(
        {
            "vehicle": vehicle.name,
            "vehicle_file": str(vehicle_path),
            "params_file": args.params,
            "spread_file": args.spread,
            "scheduler": args.scheduler,
            "plots": [str(x) for x in plots],
        }
    )
    return out


MONTECARLO = Command(
    name="montecarlo",
    help="Monte Carlo robustness of the critical ladder length (local cores or Dask)",
    description=_MONTECARLO_DESCRIPTION,
    epilog=_MONTECARLO_EPILOG.format(spread_help=SPREAD_HELP),
    add_arguments=_add_montecarlo_arguments,
    run=_run_montecarlo,
)

#: The commands of this module, in the order of `ladder-fast --help`.
COMMANDS = (LIFTOFF, MONTECARLO)

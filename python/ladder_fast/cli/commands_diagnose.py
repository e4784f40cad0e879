"""The `diagnose` subcommand of `ladder-fast` (INTERFACE.md): locate a model-vs-recording mismatch,
name the missing physics, refit it, and show the fit improve."""

from __future__ import annotations

import argparse
from typing import Any

from .framework import (
    Command,
    Context,
    InputError,
    load_params_file,
    load_recording_arg,
    vehicle_for_recordings,
)

__all__ = ["DIAGNOSE"]

_DESCRIPTION = """\
Diagnose why the model and recordings differ: fit the nominal model, locate the mismatch
(channels, part of the test, shape), test every effect of the catalogue at every location
against the residual, refit the best ones with the stiffnesses, and accept an effect only when
it lowers the Bayesian information criterion (BIC = chi^2 + k ln n) significantly and leaves a
residual consistent with the sensor noise. Up to two effects are combined.

Stiffness: a sweep among the recordings is identified first (two-run + refine); otherwise
--params P.json (as written by 'ladder-fast identify') or the vehicle file's nominal values,
refitted on the recording(s) as far as they determine them (said in the output).

Effect catalogue (INTERFACE.md): sensor_offset, sensor_gain, sensor_drift, sensor_lag,
setup_offset, setup_settling, ground_step, ground_slope, soft_ground, joint_friction,
joint_play, joint_stiffening, hinge_stiffness, tyre_progressive, tyre_stiffness,
payload_error, ladder_mode, unmodelled_mode; logger faults sensor_stuck, sensor_sign,
channel_swap, clock_offset, sensor_spikes.
"""

_EPILOG = """\
examples:
  ladder-fast diagnose alpha_sweep_clean
  ladder-fast diagnose runs/sweep_0815.csv.gz --json diag.json --plots figs
  ladder-fast diagnose runs/liftoff_p150.json --params identified.json

verdicts: clean (no missing physics found), explained (the findings explain the residual),
unexplained (structured residual that no candidate explains).
JSON keys: command, version, vehicle, wall_s, verdict, mismatch {channels, shape, where},
findings [{effect, location, params, ci95, delta_ic, evidence}], fit {before {cost, rms, ...},
after {...}}, p_before, p_after, and recordings, p_source, free_params, ranking (every refitted
candidate with its BIC change), residual_after, notes, timings_s, liftoff (critical moments of
lift-off ramps before and after), plots.
"""


def _add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "recordings",
        nargs="+",
        metavar="RECORDING",
        help="NAME.csv, NAME.csv.gz or NAME.json (or bundled names); several are diagnosed "
        "together (the effects are common to them)",
    )
    p.add_argument("--params", metavar="P.json", help="stiffness (default: identify / nominal)")
    p.add_argument(
        "--max-effects",
        type=int,
        default=2,
        metavar="N",
        help="combine at most N effects (default 2)",
    )
    p.add_argument(
        "--effects",
        metavar="LIST",
        help="comma-separated effect names to test (default: the whole catalogue)",
    )


def _run(ctx: Context) -> dict[str, Any]:
    from ..diagnose import candidates_for, diagnose
    from ..diagnose.report import plot_diagnosis

    args = ctx.args
    if args.max_effects < 0:
        raise InputError(f"--max-effects {args.max_effects}: must be >= 0")
    recs = [load_recording_arg(r) for r in args.recordings]
    vehicle, vehicle_path = vehicle_for_recordings(ctx, recs)
    params = load_params_file(args.params) if args.params else None
    cands = None
    if args.effects:
        wanted = [e.strip() for e in args.effects.split(",") if e.strip()]
        cands = candidates_for(wanted, "--effects")
    with ctx.progress(total=100, desc="diagnose", unit="%") as bar:
        done = [0]

        def progress(stage: str, frac: float) -> None:
            bar.stage(stage)
            target = int(100 * frac)
            if target > done[0]:
                bar.update(target - done[0])
                done[0] = target

        diag = diagnose(
            recs,
            vehicle,
            params,
            candidates=cands,
            max_effects=args.max_effects,
            seed=args.seed if args.seed is not None else 0,
            workers=args.workers,
            progress=progress,
        )
        progress("done", 1.0)
    ctx.say(diag.summary())
    plots = []
    if args.plots:
        plots = plot_diagnosis(diag, args.plots)
        for path in plots:
            ctx.say(f"plot: {path}")
    out = diag.to_json()
    out["vehicle"] = vehicle.name
    out["vehicle_file"] = str(vehicle_path)
    out["params_file"] = args.params
    out["plots"] = [str(x) for x in plots]
    return out


DIAGNOSE = Command(
    name="diagnose",
    help="locate a mismatch, name the missing physics, refit it",
    description=_DESCRIPTION,
    epilog=_EPILOG,
    add_arguments=_add_arguments,
    run=_run,
)

#: The commands of this module, in the order of `ladder-fast --help`.
COMMANDS = (DIAGNOSE,)

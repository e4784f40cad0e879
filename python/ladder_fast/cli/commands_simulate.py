"""The `simulate` subcommand of `ladder-fast` (INTERFACE.md): parses its options, runs
`model.replay`, writes the CSV and figures, prints the summary."""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
from typing import Any

from ..io.io_safe import check_not_input
from ..io.recording import Recording
from ..io.vehicles import find_vehicle
from ..names import PARAM_NAMES, SENSOR_CHANNELS
from .framework import (
    Command,
    Context,
    InputError,
    check_writable_file,
    import_sim,
    is_bundled_arg,
    load_params_file,
    load_recording_arg,
    load_vehicle,
    make_dir,
    params_vector,
    parse_pose,
)

_SIMULATE_DESCRIPTION = """\
Replay a recording's pose history through the model, or hold one ladder pose, and write the
16 model outputs (outrigger forces FO_*, tyre forces FW_*, chassis angles phi*, psi*) to a CSV.

With a recording, the outputs are compared with what the scales and inclinometers logged: the
RMS residual per channel (over the cells holding a reading, the plate weight added to FO_*)
next to the noise a channel should show (sqrt(noise^2 + resolution^2/12)).

Modes: --static solves the static equilibrium at every logged pose (quasi-static, fast);
--dynamic integrates the equations of motion with the ladder's elevation drive and bending
mode (MODEL.md sec. 7), locating each outrigger lift-off and touch-down.
Default: --dynamic for impulse recordings, --static for sweep and lift-off recordings (their
2 deg/s and 0.1 m/s are quasi-static) and for --pose.

Stiffness: the vehicle file's nominal values, or --params P.json as written by
'ladder-fast identify' ({"p": {"kL": ..., "kT1": ..., ...}}; names kL kG kT1 kT2 kT3 kB1 kB2
kB3 kWR kWF, N/m or N m/rad; values not given keep their nominal value).
"""

_SIMULATE_EPILOG = """\
examples:
  # replay the bundled identification sweep, figures into figs/, result as JSON
  ladder-fast simulate alpha_sweep_clean --plots figs --json result.json

  # a recording of your own, dynamically, with identified stiffness
  ladder-fast simulate runs/sweep_0815.csv.gz --dynamic --params identified.json --out sim.csv

  # one pose on the bundled vehicle: theta 90 deg (right side), alpha 45 deg, L 28 m, 180 kg
  ladder-fast simulate --vehicle alpha --pose 90,45,28,180
  ladder-fast simulate --vehicle alpha --pose -90,45,28,180 --dynamic --duration 5

output CSV: t (s), then FO_RR FO_RL FO_FR FO_FL FW_RR FW_RL FW_FR FW_FL (N, model forces
without plate weight), phi1..phi4, psi1..psi4 (rad). --out OUT.csv names the file;
--out FOLDER/ writes NAME_simulated.csv into that folder (NAME = recording name, or 'pose').
Default: NAME_simulated.csv beside the recording; for a bundled recording or --pose no CSV is
written unless --out is given (never into the current folder unasked). No output may replace an
input (exit 2).
--pose --dynamic: --duration at most 3600 s and at most 1000000 output rows (--duration/--dt).
JSON keys: command, version, vehicle, wall_s, mode, recording, outputs_csv, events (list of
{t, outrigger, kind: liftoff|touchdown}; static mode: the first row showing the new contact
state), rms_residual and noise (per channel, null without a recording), params, rows, plots.
"""


def _add_simulate_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "recording",
        nargs="?",
        metavar="RECORDING",
        help="NAME.csv, NAME.csv.gz or NAME.json (the pair is found from either), or the name "
        "of a bundled recording",
    )
    p.add_argument(
        "--pose",
        metavar="THETA_DEG,ALPHA_DEG,L,PAYLOAD",
        help="hold one pose instead of a recording (needs --vehicle): swing angle and elevation "
        "in degrees, ladder length in m, cage payload in kg",
    )
    mode = p.add_mutually_exclusive_group()
    mode.add_argument(
        "--static", dest="mode", action="store_const", const="static", help="static equilibria"
    )
    mode.add_argument(
        "--dynamic", dest="mode", action="store_const", const="dynamic", help="time integration"
    )
    p.add_argument("--params", metavar="P.json", help="stiffness parameters (default: nominal)")
    p.add_argument(
        "--out",
        metavar="OUT.csv",
        help="outputs CSV, or a folder for NAME_simulated.csv (default: beside the recording; "
        "none for a bundled recording or --pose)",
    )
    p.add_argument(
        "--duration",
        type=float,
        default=10.0,
        metavar="S",
        help=f"with --pose --dynamic: how long to hold the pose (s, default 10, at most "
        f"{MAX_DURATION_S:g})",
    )
    p.add_argument(
        "--dt",
        type=float,
        default=0.01,
        metavar="S",
        help=f"with --pose --dynamic: output step (s, default 0.01; at most {MAX_SAMPLES} rows)",
    )


#: simulate --pose --dynamic: longest --duration (s) and most output rows (--duration / --dt),
#: checked before anything is allocated (the 16 outputs of a million rows are 128 MB).
MAX_DURATION_S = 3600.0
MAX_SAMPLES = 1_000_000


def _simulate_out_path(args: argparse.Namespace, name: str, rec: Recording | None) -> Path | None:
    """Where simulate writes its CSV: --out (a file, or a folder for NAME_simulated.csv), else
    beside a recording of the user's; None for a bundled recording or --pose without --out."""
    filename = f"{name}_simulated.csv"
    if args.out:
        out = Path(args.out)
        if out.is_dir() or args.out.endswith(("/", os.sep)):
            make_dir(out, "--out")
            out = out / filename
        check_writable_file(out, "--out")
        return out
    if rec is None or rec.path is None or is_bundled_arg(args.recording):
        return None
    return Path(rec.path).parent / filename


def _check_pose_time_axis(duration: float, dt: float) -> None:
    if not (math.isfinite(duration) and 0 < duration <= MAX_DURATION_S):
        raise InputError(f"--duration {duration:g}: must be > 0 s and at most {MAX_DURATION_S:g} s")
    if not (math.isfinite(dt) and 0 < dt <= duration):
        raise InputError(f"--dt {dt:g}: must be > 0 s and at most --duration ({duration:g} s)")
    rows = math.floor(duration / dt + 0.5) + 1
    if rows > MAX_SAMPLES:
        raise InputError(
            f"--dt {dt:g}: {duration:g} s / {dt:g} s gives {rows} output rows, more than "
            f"{MAX_SAMPLES}; give a larger --dt"
        )


def _run_simulate(ctx: Context) -> dict[str, Any]:
    args = ctx.args
    if args.recording and args.pose:
        raise InputError("simulate: give either RECORDING or --pose, not both")
    if not args.recording and not args.pose:
        raise InputError("simulate: give a RECORDING, or --vehicle V --pose THETA,ALPHA,L,PAYLOAD")
    rec: Recording | None = None
    pose = None
    if args.pose:
        if not args.vehicle:
            raise InputError("simulate --pose needs --vehicle PATH (or a bundled name: alpha)")
        pose = parse_pose(args.pose)
        vehicle_path = find_vehicle(args.vehicle)
        name = "pose"
    else:
        rec = load_recording_arg(args.recording)
        vehicle_path = find_vehicle(
            args.vehicle,
            name=rec.vehicle,
            recording_path=rec.path,
            source=f"{rec.sidecar_path} key 'vehicle'",
        )
        name = rec.name
    overrides = load_params_file(args.params) if args.params else {}
    if args.pose and (args.mode or "static") == "dynamic":
        _check_pose_time_axis(args.duration, args.dt)
    out_path = _simulate_out_path(args, name, rec)
    if out_path is not None:
        check_not_input(out_path, "--out")

    with ctx.progress(total=4, desc=f"simulate {name}", unit="step") as bar:
        bar.stage("loading the vehicle")
        sim = import_sim()
        from ..model import replay

        vehicle = load_vehicle(sim, vehicle_path)
        p = params_vector(vehicle, overrides)
        mode = args.mode or replay.default_mode(rec)
        bar.update()
        bar.stage(f"{mode} simulation")
        t, poses = replay.pose_history(rec, pose, mode, args.duration, args.dt)
        run = replay.replay(vehicle, t, poses, mode, p)
        y, events = run.y, run.events
        bar.update()
        bar.stage("writing outputs")
        if out_path is not None:
            replay.write_outputs_csv(out_path, t, y, "--out")
        rms = noise = sensors = None
        if rec is not None:
            sensors, rms, noise = replay.residual_table(rec, y, vehicle, str(vehicle_path))
        bar.update()
        bar.stage("plotting")
        plots: list[Path] = []
        if args.plots:
            plots = replay.plot_replay(args.plots, name, mode, t, y, rec, sensors)
        bar.update()

    ctx.say(
        f"simulate: {name}"
        + (f" ({rec.test}, {len(rec)} rows)" if rec is not None else f" {args.pose}")
        + f" on vehicle {vehicle.name} ({vehicle_path}), {mode}, "
        + (f"params from {args.params}" if args.params else "nominal stiffness")
    )
    if out_path is not None:
        ctx.say(f"outputs: {out_path} ({len(t)} rows)")
    else:
        ctx.say(f"outputs: {len(t)} rows, no CSV written (give --out FILE.csv or --out FOLDER/)")
    if rec is None and len(t) == 1:
        for key, value in zip(SENSOR_CHANNELS, y[0] + 0.0, strict=True):  # + 0.0: no "-0"
            if key.startswith("F"):
                note = "  (unloaded: lifted off)" if key.startswith("FO") and value == 0 else ""
                ctx.say(f"{key:<8} {value:>12.1f} N{note}")
            else:
                ctx.say(f"{key:<8} {value:>12.4e} rad")
    if events:
        shown = ", ".join(f"{e['outrigger']} {e['kind']} at t={e['t']:.3f} s" for e in events[:8])
        more = f" (+{len(events) - 8} more)" if len(events) > 8 else ""
        ctx.say(f"events: {len(events)}: {shown}{more}")
    else:
        ctx.say("events: none (no outrigger lifts off or touches down)")
    if rms is not None and noise is not None:
        ctx.say(f"{'channel':<8} {'rms residual':>14} {'noise':>12} {'ratio':>7}")
        for key in SENSOR_CHANNELS:
            r, s = rms[key], noise[key]
            unit = "N" if key.startswith("F") else "rad"
            if r is None:
                ctx.say(f"{key:<8} {'no samples':>14} {s:>10.4g} {unit:<3}")
            else:
                ctx.say(f"{key:<8} {r:>12.4g} {unit:<3} {s:>8.4g} {unit:<3} {r / s:>5.2f}")
    for path in plots:
        ctx.say(f"plot: {path}")
    return {
        "vehicle": vehicle.name,
        "mode": mode,
        "recording": rec.name if rec is not None else None,
        "vehicle_file": str(vehicle_path),
        "outputs_csv": None if out_path is None else str(out_path),
        "rows": len(t),
        "events": events,
        "rms_residual": rms,
        "noise": noise,
        "params": dict(zip(PARAM_NAMES, p.tolist(), strict=True)),
        "params_file": args.params,
        "plots": [str(x) for x in plots],
    }


SIMULATE = Command(
    name="simulate",
    help="replay a recording (or hold one pose) through the model",
    description=_SIMULATE_DESCRIPTION,
    epilog=_SIMULATE_EPILOG,
    add_arguments=_add_simulate_arguments,
    run=_run_simulate,
)

#: The commands of this module, in the order of `ladder-fast --help`.
COMMANDS = (SIMULATE,)

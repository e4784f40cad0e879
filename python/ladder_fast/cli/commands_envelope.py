"""The `envelope` subcommand of `ladder-fast` (INTERFACE.md): static and dynamic outreach limits."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from ..io.io_safe import check_not_input, protect
from ..io.vehicles import find_vehicle
from .framework import (
    Command,
    Context,
    InputError,
    check_payload_holds,
    import_sim,
    load_params_file,
    load_vehicle,
    params_vector,
    parse_angle_list,
)

__all__ = ["COMMANDS", "ENVELOPE"]

_DESCRIPTION = """\
The outreach limit of a swing-angle list, statically and under a maneuver: for each angle the
longest ladder length at which no outrigger fully unloads (force FO stays > 0).

Static: the lift-off of the static path over the vehicle's length range (as `liftoff`).
Dynamic: dynamic simulations of MODEL.md with the maneuver's load history (the elevation drive
and the ladder's first vertical bending mode, sec. 7, one-way), each from the static equilibrium
at rest, run until the response has shown every extreme (the drive settled, then two periods of
the ladder mode). The dynamic limit is bracketed between length_min and the static limit (a
run at the static limit starts with an outrigger unloaded) and narrowed to --tol by runs at two
lengths per angle per step (a secant step on the least outrigger force, else the thirds of the
bracket), every angle of a step in parallel. L_crit_dynamic is the bracket's holding end.

Maneuvers (all raise the ladder, as the impulse test):
  elevation_start_stop      the drive at its maximum rate ([ladder] elevation_rate_max_deg)
                            for 0.5 s from rest, then stopped (the impulse test; default)
  elevation_emergency_stop  the drive at full rate for 3 s (up to speed), then the command
                            dropped to zero at once
  FILE.csv                  your own: header t,elevation_rate (s, deg/s), one command per row,
                            each held until the next row; |rate| <= the drive's maximum
Slewing maneuvers are not available yet: they need the ladder's horizontal bending mode, which
the model does not contain.
"""

_EPILOG = """\
examples:
  ladder-fast envelope --vehicle alpha --theta-deg 0:360:10 --params params.json --plot env.png
  ladder-fast envelope --vehicle alpha --theta-deg 90,120,180 --maneuver elevation_emergency_stop
  ladder-fast envelope --vehicle alpha --theta-deg 120 --maneuver my_stop.csv --json env.json

--theta-deg: a list (90,120,150) or START:STOP:STEP (STOP excluded). Defaults: --alpha-deg 45,
--payload 0 kg, --maneuver elevation_start_stop, --tol 0.01 m.
An angle where no length of the vehicle's range unloads an outrigger reports "no limit in
range" (L_crit null), not an error. --plot FILE writes the polar outreach diagram (static and
dynamic limit, beside it the margin lost in percent); --plots DIR the same as
DIR/envelope_outreach.png.

JSON keys: command, version, vehicle, wall_s, per_theta (list of {theta_deg, L_crit_static,
L_crit_dynamic (m), outrigger, min_force_margin (N, the least FO over the run at
L_crit_dynamic), static_status, dynamic_status ("limit", "no limit in range", "unloaded at
length_min"), loss_pct (100 (1 - L_crit_dynamic / L_crit_static)), bracket, runs, notes}),
maneuver (name, description, source, t, elevation_rate_deg_s), alpha_deg, payload,
length_range, tol_m, dynamic_runs, bisection_steps, definitions, params_file, plots.
"""

_MAX_TOL = 1.0  # m: a coarser limit says nothing a crane chart can use


def _add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--theta-deg", required=True, metavar="LIST", help="swing angles (deg): 90,120 or A:B:STEP"
    )
    p.add_argument("--alpha-deg", type=float, default=45.0, metavar="A", help="elevation (45)")
    p.add_argument("--payload", type=float, default=0.0, metavar="KG", help="cage payload (0)")
    p.add_argument(
        "--maneuver",
        default="elevation_start_stop",
        metavar="NAME",
        help="elevation_start_stop (default), elevation_emergency_stop, or a CSV table",
    )
    p.add_argument("--params", metavar="P.json", help="stiffness (identify's JSON or {'p': ...})")
    p.add_argument("--plot", metavar="FILE", help="write the polar outreach diagram (PNG) to FILE")
    p.add_argument(
        "--tol", type=float, default=0.01, metavar="M", help="width of the final bracket (0.01 m)"
    )


def _check_plot_path(path: Path) -> None:
    if path.is_dir():
        raise InputError(f"--plot {path}: is a directory, expected a file name (e.g. env.png)")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(f"--plot {path}: folder {parent} does not exist")
    check_not_input(path, "--plot")


def _run(ctx: Context) -> dict[str, Any]:
    from ..dynamics.envelope import dynamic_envelope, plot_envelope
    from ..dynamics.maneuvers import get_maneuver

    args = ctx.args
    if not args.vehicle:
        raise InputError("envelope needs --vehicle PATH (or a bundled name: alpha)")
    thetas = parse_angle_list(args.theta_deg)
    bad = [th for th in thetas if not -360.0 <= th <= 360.0]
    if bad:
        raise InputError(f"--theta-deg {bad[0]:g}: must be within -360..360 deg")
    if not (math.isfinite(args.alpha_deg) and -90.0 <= args.alpha_deg <= 90.0):
        raise InputError(f"--alpha-deg {args.alpha_deg:g}: must be within -90..90 deg")
    if not (math.isfinite(args.payload) and args.payload >= 0):
        raise InputError(f"--payload {args.payload:g}: must be >= 0 kg")
    if not (math.isfinite(args.tol) and 0 < args.tol <= _MAX_TOL):
        raise InputError(f"--tol {args.tol:g}: must be within 0 .. {_MAX_TOL:g} m (and > 0)")
    vehicle_path = find_vehicle(args.vehicle)
    sim = import_sim()
    vehicle = load_vehicle(sim, vehicle_path)
    alpha = math.radians(args.alpha_deg)
    sim.check_poses(
        vehicle,
        [[0.0, alpha, float(vehicle.ladder["length_min"]), args.payload]],
        where=f"--alpha-deg {args.alpha_deg:g}",
    )
    maneuver = get_maneuver(args.maneuver, vehicle)
    if maneuver.source is not None:
        protect(maneuver.source)
    plot_paths: list[Path] = []
    if args.plot:
        plot_paths.append(Path(args.plot))
    if args.plots:
        plot_paths.append(Path(args.plots) / "envelope_outreach.png")
    for path in plot_paths:
        _check_plot_path(path)
    overrides = load_params_file(args.params) if args.params else {}
    p = params_vector(vehicle, overrides)
    check_payload_holds(sim, vehicle, vehicle_path, thetas, args.alpha_deg, args.payload, p)
    with ctx.progress(desc="envelope", unit="run") as bar:
        bar.stage(f"{len(thetas)} angle(s), {maneuver.name}")
        env = dynamic_envelope(
            vehicle,
            thetas,
            maneuver,
            alpha_deg=args.alpha_deg,
            payload=args.payload,
            p=p,
            tol=args.tol,
            workers=args.workers,
            progress=bar.update,
        )
    plots = [plot_envelope(env, path) for path in plot_paths]
    ctx.say(
        f"envelope: vehicle {vehicle.name} ({vehicle_path}), {len(thetas)} angle(s), alpha "
        f"{args.alpha_deg:g} deg, payload {args.payload:g} kg"
    )
    ctx.say(f"maneuver {maneuver.name}: {maneuver.description}")
    ctx.say(env.table())
    losses = [r.loss_pct for r in env.rows if r.loss_pct is not None]
    if losses:
        worst = max(env.rows, key=lambda r: -1.0 if r.loss_pct is None else r.loss_pct)
        ctx.say(
            f"margin lost to dynamics: {min(losses):.1f}-{max(losses):.1f} % (most at theta "
            f"{worst.theta_deg:g} deg: {worst.L_crit_static:.3f} -> {worst.L_crit_dynamic:.3f} m)"
        )
    for r in env.rows:
        for note in r.notes:
            ctx.say(f"note: theta {r.theta_deg:g} deg: {note}")
    ctx.say(f"{env.runs} dynamic runs in {env.steps} steps, {env.wall_s:.2f} s")
    for path in plots:
        ctx.say(f"plot: {path}")
    out = env.to_json()
    out.update(
        {
            "vehicle": vehicle.name,
            "vehicle_file": str(vehicle_path),
            "params_file": args.params,
            "plots": [str(x) for x in plots],
        }
    )
    return out


ENVELOPE = Command(
    name="envelope",
    help="static and dynamic outreach limit per swing angle under a maneuver",
    description=_DESCRIPTION,
    epilog=_EPILOG,
    add_arguments=_add_arguments,
    run=_run,
)

#: The commands of this module, in the order of `ladder-fast --help`.
COMMANDS = (ENVELOPE,)

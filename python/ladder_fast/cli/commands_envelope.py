"""The `envelope` subcommand of `ladder-fast` (INTERFACE.md): static and dynamic outreach limits."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from ..io.io_safe import check_not_input, protect, read_json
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
and the ladder's first vertical bending mode, sec. 7; a slew: also the slew drive's ramp, the
first horizontal bending mode and the slewing inertia loads, docs/LADDER_MODES.md; one-way),
each from the static equilibrium at rest, run until the response has shown every extreme (the
drives settled, then two periods of the slower ladder mode). The dynamic limit is bracketed
between length_min and the static limit (a run at the static limit starts with an outrigger
unloaded) and narrowed to --tol by runs at two lengths per angle per step (a secant step on the
least outrigger force, else the thirds of the bracket), every angle of a step in parallel.
L_crit_dynamic is the bracket's holding end.

Maneuvers (the elevation ones raise the ladder, as the impulse test; the slew ones turn it
clockwise seen from above, from rest at each swing angle of the list):
  elevation_start_stop      the drive at its maximum rate ([ladder] elevation_rate_max_deg)
                            for 0.5 s from rest, then stopped (the impulse test; default)
  elevation_emergency_stop  the drive at full rate for 3 s (up to speed), then the command
                            dropped to zero at once
  slew_start_stop           the slew drive from rest to its maximum rate ([ladder]
                            slew_rate_max_deg, default 6 deg/s) with its ramp (slew_ramp_time,
                            default 2 s), then stopped with the same ramp
  slew_emergency_stop       the slew drive up to its maximum rate, 1 s at it, then stopped with
                            the emergency ramp (slew_emergency_ramp_time, default 0.5 s)
  FILE.csv                  your own: header t,elevation_rate or t,slew_rate or
                            t,elevation_rate,slew_rate (s, deg/s), one command per row, each
                            held until the next row; |rate| <= the drive's maximum; a slew rate
                            is reached with the drive's ramp
"""

_EPILOG = """\
examples:
  ladder-fast envelope --vehicle alpha --theta-deg 0:360:10 --params params.json --plot env.png
  ladder-fast envelope --vehicle alpha --theta-deg 90,120,180 --maneuver elevation_emergency_stop
  ladder-fast envelope --vehicle alpha --theta-deg 0:360:10 --maneuver slew_start_stop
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
length_min"), loss_pct (100 (1 - L_crit_dynamic / L_crit_static)), bracket, runs, notes,
L_crit_static_path (a slew: the least static limit over the angles it passes, every 1 deg)}),
maneuver (name, description, source, t, elevation_rate_deg_s; a slew also slew_t,
slew_rate_deg_s, slew_accel_deg_s2), alpha_deg, payload,
length_range, tol_m, dynamic_runs, bisection_steps, definitions, params_file, plots.

Monte Carlo (--samples N): the dynamic limit's uncertainty. N samples of the inputs of
`ladder-fast montecarlo` (the same draws for the same --seed): stiffness log-normal from the
--params file's identification intervals (ci95/std_rel; else 5 %), the set-up offset of each
plate (its ground height, 1 mm), payload (10 kg) and swing angle (0.5 deg), or --spread
SPEC.json (the keys of `montecarlo --help`); each sample's static and dynamic limits at every
angle, the samples on --workers local threads or a Dask cluster (--scheduler ADDRESS); the
result does not depend on where it ran. JSON key montecarlo: samples, seed, spread, wall_s,
scheduler, per_theta (list of {theta_deg, L_crit_dynamic_nominal, L_crit_static_nominal,
L_crit_dynamic_quantiles and L_crit_static_quantiles ({"0.05", "0.5", "0.95"}: m, null beyond
length_max), p_no_dynamic_limit, loss_pct_median}), quantiles, notes, definitions.
  ladder-fast envelope --vehicle alpha --theta-deg 90,150 --maneuver slew_start_stop \
      --params params.json --samples 200 --seed 1 --json env_mc.json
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
        help="elevation_start_stop (default), elevation_emergency_stop, slew_start_stop, "
        "slew_emergency_stop, or a CSV table",
    )
    p.add_argument("--params", metavar="P.json", help="stiffness (identify's JSON or {'p': ...})")
    p.add_argument("--plot", metavar="FILE", help="write the polar outreach diagram (PNG) to FILE")
    p.add_argument(
        "--tol", type=float, default=0.01, metavar="M", help="width of the final bracket (0.01 m)"
    )
    p.add_argument(
        "--samples",
        type=int,
        metavar="N",
        help="Monte Carlo of the dynamic limit: N samples of stiffness, set-up offsets, payload",
    )
    p.add_argument(
        "--spread", metavar="SPEC.json", help="input distributions (as `montecarlo --spread`)"
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run the Monte Carlo samples on a Dask cluster (distributed.Client(ADDRESS))",
    )
    p.add_argument(
        "--scheduler-timeout",
        type=float,
        default=10.0,
        metavar="S",
        help="seconds to wait for the Dask scheduler (default 10)",
    )


#: Most Monte Carlo samples of the dynamic limit (each an envelope of dynamic runs).
_MAX_SAMPLES = 100_000


def _spread_for(args: argparse.Namespace, params_obj: Any) -> Any:
    """The input distributions: DEFAULT_SPREAD, the --params file's identification intervals
    (its ci95/std_rel), then --spread (as `ladder-fast montecarlo`)."""
    from ..liftoff.montecarlo import (
        DEFAULT_SPREAD,
        load_spread_file,
        parse_spread,
        spread_from_params,
    )

    spread = DEFAULT_SPREAD
    from_params = True
    spec = None
    if args.spread:
        spec = load_spread_file(args.spread)
        _, from_params = parse_spread(spec, str(args.spread))  # validates, names the key
    if params_obj is not None and from_params:
        spread = spread_from_params(params_obj, str(args.params), spread) or spread
    if spec is not None:
        spread, _ = parse_spread(spec, str(args.spread), spread)
    return spread


def _client(args: argparse.Namespace) -> Any:
    try:
        from distributed import Client
    except ImportError:
        raise InputError(
            f"--scheduler {args.scheduler}: needs dask[distributed], which is not installed: "
            "pip install 'dask[distributed]' (or 'ladder_fast[dask]')"
        ) from None
    try:
        return Client(args.scheduler, timeout=f"{max(args.scheduler_timeout, 0.1)}s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise InputError(f"--scheduler {args.scheduler}: cannot connect ({exc})") from None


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
    if args.samples is not None and not 1 <= args.samples <= _MAX_SAMPLES:
        raise InputError(f"--samples {args.samples}: must be within 1 .. {_MAX_SAMPLES}")
    for opt, val in (("--spread", args.spread), ("--scheduler", args.scheduler)):
        if val and args.samples is None:
            raise InputError(f"{opt} {val}: needs --samples N (the Monte Carlo of the limit)")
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
    spread = None
    if args.samples is not None:
        spread = _spread_for(args, read_json(args.params) if args.params else None)
        if args.spread:
            protect(args.spread)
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
    mc_result = None
    if args.samples is not None:
        from ..dynamics.envelope_mc import run_envelope_montecarlo

        client = _client(args) if args.scheduler else None
        seed = args.seed if args.seed is not None else int(ctx.rng.integers(2**62))
        try:
            with ctx.progress(total=args.samples, desc="envelope Monte Carlo", unit="sample") as b:
                mc_result = run_envelope_montecarlo(
                    vehicle,
                    thetas,
                    maneuver,
                    args.samples,
                    alpha_deg=args.alpha_deg,
                    payload=args.payload,
                    p=p,
                    spread=spread,
                    seed=seed,
                    tol=args.tol,
                    executor=client,
                    workers=args.workers,
                    progress=b.update,
                    nominal=env,
                )
        finally:
            if client is not None:
                client.close()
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
    if mc_result is not None:
        ctx.say(
            f"Monte Carlo of the dynamic limit: {mc_result.samples} samples (seed "
            f"{mc_result.seed}), {mc_result.wall_s:.1f} s"
            + (f" on {mc_result.scheduler}" if mc_result.scheduler else "")
        )
        ctx.say(mc_result.table())
    for path in plots:
        ctx.say(f"plot: {path}")
    out = env.to_json()
    if mc_result is not None:
        out["montecarlo"] = mc_result.to_json()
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

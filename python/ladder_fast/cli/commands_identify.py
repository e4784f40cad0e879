"""The `identify` and `sensitivity` subcommands of `ladder-fast` (INTERFACE.md)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from ..io.io_safe import read_json
from ..names import SENSOR_CHANNELS
from .framework import (
    Command,
    Context,
    InputError,
    Progress,
    load_params_file,
    load_recording_arg,
    params_vector,
    vehicle_for_recordings,
)

__all__ = ["IDENTIFY", "SENSITIVITY", "load_bounds_file"]


def load_bounds_file(path: str) -> dict[str, Any]:
    """--bounds B.json: {name: [low, high]} (N/m or N m/rad); errors name the file."""
    p = Path(path)
    obj = read_json(p, "--bounds")
    if isinstance(obj, dict) and set(obj) == {"bounds"}:
        obj = obj["bounds"]
    if not isinstance(obj, dict) or not obj:
        raise InputError(
            f'{p}: expected a JSON object {{name: [low, high]}}, e.g. {{"kWF": [1e6, 2e7]}}'
        )
    return obj


class _Bars:
    """One tqdm bar per identification stage, switched when the stage changes."""

    def __init__(self, ctx: Context, totals: dict[str, int | None]):
        self.ctx = ctx
        self.totals = totals
        self.name: str | None = None
        self.done = 0
        self.bar: Progress | None = None

    def __call__(self, run: str, iteration: int, total: int | None, cost: float) -> None:
        if run != self.name:
            self.close()
            self.name = run
            self.done = 0
            self.bar = self.ctx.progress(
                total=self.totals.get(run, total), desc=f"identify {run}", unit="it"
            )
            self.bar.__enter__()
        assert self.bar is not None
        self.bar.stage(f"cost {cost:.4g}")
        self.bar.update(iteration - self.done)
        self.done = iteration

    def close(self) -> None:
        if self.bar is not None:
            self.bar.__exit__(None, None, None)
            self.bar = None


# ---------------------------------------------------------------------------------------------
# identify

_IDENTIFY_DESCRIPTION = """\
Identify the stiffness parameters p (kL kG kT1 kT2 kT3 kB1 kB2 kB3 kWR kWF) from quasi-static
sweep recordings (theta through a full turn and back at constant alpha, L and payload).

Each channel of each turn direction is approximated by a Fourier series in theta (the outrigger
forces with the plate-weight floor FO = max(FO_min, series)); the cost compares the static
model on a theta grid with these approximations, each channel in units of its sensor noise.
  --method two-run (default, the paper's): Run 1, differential evolution on kL, kWR, kWF with
    kT, kB at the vehicle file's FEM values and kG fixed (the whole population simulated in
    one batched call per generation); Run 2, Nelder-Mead on kT1..3, kB1..3, kWR, kWF.
  --method all-at-once: one differential evolution over every parameter but kG.
Then (unless --no-refine) all identified parameters are refined together on the samples
themselves (Gauss-Newton with the exact sensitivities): the approximations' truncation error
near the lift-off kinks would otherwise bias p by several standard deviations.
Uncertainty: Fisher information of the samples at the optimum with each channel's noise level;
95 % intervals simultaneous over the identified parameters (Bonferroni), or --interval marginal.
An optimum pinned at a bound is an error naming the parameter (widen --bounds).
"""

_IDENTIFY_EPILOG = """\
examples:
  ladder-fast identify alpha_sweep_clean --json p.json --plots figs
  ladder-fast identify runs/sweep_a.csv.gz runs/sweep_b.csv.gz --method all-at-once --seed 1
  ladder-fast identify sweep.json --bounds bounds.json        # {"kWF": [1e6, 2e7], ...}

JSON keys: command, version, vehicle, wall_s, method, recordings, p (all 10), ci95 ({name: [low,
high]} for the identified), ci95_marginal, fixed, mae (per channel, N or rad: mean absolute error
of readings vs the simulation at the samples' poses), cost (the grid cost), runs (list of {name,
method, params, evaluations, wall_s, cost}), std_rel, chi2_reduced, offsets, warnings, plots.
Use the result as --params of the other commands (they read its "p").
"""


def _add_identify_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "recordings",
        nargs="+",
        metavar="RECORDING",
        help="sweep recordings: NAME.csv, NAME.csv.gz or NAME.json, or bundled names",
    )
    p.add_argument(
        "--method",
        choices=("two-run", "all-at-once"),
        default="two-run",
        help="two-run (default, the paper's) or all-at-once (one global run, for comparison)",
    )
    p.add_argument(
        "--bounds",
        metavar="B.json",
        help="search bounds {name: [low, high]} in N/m or N m/rad (default 0.2x..5x nominal), "
        'e.g. {"kWF": [1e6, 2e7]}',
    )
    p.add_argument(
        "--no-refine",
        action="store_true",
        help="stop after the paper's runs (no final Gauss-Newton on the samples)",
    )
    p.add_argument(
        "--estimate-offsets",
        action="store_true",
        help="estimate a constant offset per inclinometer channel with p (default off: a real "
        "sensor offset should stay visible to 'diagnose')",
    )
    p.add_argument(
        "--interval",
        choices=("simultaneous", "marginal"),
        default="simultaneous",
        help="95 %% intervals for all identified parameters at once (default) or each alone",
    )
    p.add_argument(
        "--order",
        type=int,
        metavar="N",
        help="Fourier order of the approximations (default: up to 16, as the samples allow)",
    )
    p.add_argument(
        "--grid-step",
        type=float,
        default=10.0,
        metavar="DEG",
        help="theta grid of the cost (deg, default 10)",
    )
    p.add_argument(
        "--popsize", type=int, default=10, metavar="N", help="DE population per parameter (10)"
    )
    p.add_argument(
        "--maxiter",
        type=int,
        metavar="N",
        help="DE generations at most (default 60 two-run, 150 all-at-once)",
    )


#: Largest --popsize and --maxiter: beyond them differential evolution runs for days.
MAX_POPSIZE = 1000
MAX_MAXITER = 100_000


def _positive_int(value: int | None, option: str, upper: int | None = None) -> None:
    if value is not None and value < 1:
        raise InputError(f"{option} {value}: must be at least 1")
    if value is not None and upper is not None and value > upper:
        raise InputError(f"{option} {value}: must be at most {upper}")


def _run_identify(ctx: Context) -> dict[str, Any]:
    from ..identify.identification import METHODS, identify, plot_identification

    args = ctx.args
    _positive_int(args.order, "--order")
    _positive_int(args.popsize, "--popsize", MAX_POPSIZE)
    _positive_int(args.maxiter, "--maxiter", MAX_MAXITER)
    if not (math.isfinite(args.grid_step) and 0 < args.grid_step <= 45):
        raise InputError(f"--grid-step {args.grid_step}: must be within (0, 45] deg")
    assert args.method in METHODS
    recs = [load_recording_arg(r) for r in args.recordings]
    bounds = load_bounds_file(args.bounds) if args.bounds else None
    vehicle, vehicle_path = vehicle_for_recordings(ctx, recs)
    if bounds is not None:
        from ..identify.identification import parse_bounds

        parse_bounds(vehicle, bounds, source=str(args.bounds))  # bad keys name the file
    maxiter = args.maxiter or (60 if args.method == "two-run" else 150)
    bars = _Bars(ctx, {"run1": maxiter, "all-at-once": maxiter, "run2": None, "refine": None})
    try:
        result = identify(
            recs,
            vehicle,
            method=args.method,
            bounds=bounds,
            seed=args.seed,  # None: identify's default seed (recorded in the result)
            workers=ctx.workers,
            progress=bars,
            refine=not args.no_refine,
            estimate_offsets=args.estimate_offsets,
            order=args.order,
            grid_step_deg=args.grid_step,
            popsize=args.popsize,
            maxiter=maxiter,
            interval=args.interval,
        )
    finally:
        bars.close()

    plots: list[Path] = []
    if args.plots:
        plots = plot_identification(args.plots, recs, result, vehicle)

    names = ", ".join(f"{r.name} ({r.test}, {len(r)} rows)" for r in recs)
    ctx.say(
        f"identify: {names} on vehicle {vehicle.name} ({vehicle_path}), method {args.method}, "
        f"seed {result.seed}"
    )
    ctx.say(result.table(vehicle.nominal_p))
    ctx.say(f"intervals: 95 % {result.interval} (z = {result.z_interval:.3f})")
    ctx.say("fit per channel (MAE of readings vs simulation at the samples' poses):")
    for i in range(0, len(SENSOR_CHANNELS), 4):
        parts = []
        for key in SENSOR_CHANNELS[i : i + 4]:
            v = result.mae[key]
            parts.append(f"{key} {v:8.1f} N" if key.startswith("F") else f"{key} {v:.3e} rad")
        ctx.say("  " + "   ".join(parts))
    ctx.say(
        f"cost {result.cost:.6g}, reduced chi^2 of the samples {result.chi2_reduced:.3f} "
        f"({result.n_samples} readings)"
    )
    for run in result.runs:
        ctx.say(
            f"  {run['name']:<12} {run['method']:<48} {run['evaluations']:>6} evaluations "
            f"{run['wall_s']:>7.2f} s  cost {run['cost']:.6g}"
        )
    if result.offsets:
        for rec, off in zip(recs, result.offsets, strict=True):
            ctx.say(f"offsets {rec.name}: " + ", ".join(f"{k} {v:+.2e}" for k, v in off.items()))
    for note in result.warnings:
        ctx.say(f"warning: {note}")
    for path in plots:
        ctx.say(f"plot: {path}")
    out = result.to_json()
    out.update(
        {
            "vehicle": vehicle.name,
            "vehicle_file": str(vehicle_path),
            "recordings": [r.name for r in recs],
            "plots": [str(p) for p in plots],
        }
    )
    return out


IDENTIFY = Command(
    name="identify",
    help="identify the stiffness from sweep recordings (two-run or all-at-once)",
    description=_IDENTIFY_DESCRIPTION,
    epilog=_IDENTIFY_EPILOG,
    add_arguments=_add_identify_arguments,
    run=_run_identify,
)


# ---------------------------------------------------------------------------------------------
# sensitivity

_SENSITIVITY_DESCRIPTION = """\
Scaled sensitivity analysis of the stiffness parameters along a recording's poses (paper sec.
3.3): parameters scaled to 1 at their value, outputs by their largest magnitude along the
recording, the Fisher information matrix of the 16 static outputs with the exact sensitivities,
its eigenvalues (descending) and the parameter each eigenvector points to (its largest entry),
and the local identifiability test (rank of the sensitivity matrix).
Stiffness: the vehicle file's nominal values, or --params P.json (e.g. identify's JSON).
"""

_SENSITIVITY_EPILOG = """\
examples:
  ladder-fast sensitivity alpha_sweep_clean
  ladder-fast sensitivity sweep.json --params p.json --plots figs --json sens.json

JSON keys: command, version, vehicle, wall_s, eigenvalues (descending), eigen_parameter,
eigen_weight, rank, identifiable, params, p, param_norm (own scaled sensitivity), param_std
(scaled uncertainty with all others free), ranking (best to worst determined), condition,
singular_values, eigenvectors (rows = params, columns = eigenvalues), y_max, n_poses, plots.
"""


def _add_sensitivity_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "recording",
        metavar="RECORDING",
        help="NAME.csv, NAME.csv.gz or NAME.json (any test kind; a sweep is the paper's), or "
        "a bundled name",
    )
    p.add_argument("--params", metavar="P.json", help="stiffness (default: nominal)")
    p.add_argument(
        "--stride", type=int, default=1, metavar="N", help="use every N-th row (default 1)"
    )
    p.add_argument(
        "--rank-rtol",
        type=float,
        metavar="X",
        help="relative tolerance of the rank test (default: rows x machine epsilon)",
    )


def _run_sensitivity(ctx: Context) -> dict[str, Any]:
    from ..model.sensitivity import plot_eigenvalues, sensitivity_from_recording

    args = ctx.args
    _positive_int(args.stride, "--stride")
    if args.rank_rtol is not None and not (0 < args.rank_rtol < 1):
        raise InputError(f"--rank-rtol {args.rank_rtol}: must be within (0, 1)")
    rec = load_recording_arg(args.recording)
    overrides = load_params_file(args.params) if args.params else {}
    with ctx.progress(total=2, desc=f"sensitivity {rec.name}", unit="step") as bar:
        vehicle, vehicle_path = vehicle_for_recordings(ctx, [rec])
        p = params_vector(vehicle, overrides)
        bar.update()
        result = sensitivity_from_recording(
            rec, vehicle, p, stride=args.stride, rank_rtol=args.rank_rtol
        )
        bar.update()
    plots = []
    if args.plots:
        plots.append(
            plot_eigenvalues(
                result,
                Path(args.plots) / f"{rec.name}_sensitivity_eigenvalues.png",
                title=f"{rec.name}: eigenvalues of the scaled Fisher information "
                f"(rank {result.rank}/{len(result.params)})",
            )
        )
    ctx.say(
        f"sensitivity: {rec.name} ({rec.test}, {result.n_poses} poses) on vehicle {vehicle.name} "
        f"({vehicle_path}), " + (f"params from {args.params}" if args.params else "nominal p")
    )
    ctx.say(result.table())
    ranking = result.ranking()
    ctx.say(f"best to worst determined: {', '.join(ranking)}")
    for path in plots:
        ctx.say(f"plot: {path}")
    out = result.to_json()
    out.update(
        {
            "vehicle": vehicle.name,
            "vehicle_file": str(vehicle_path),
            "recording": rec.name,
            "params_file": args.params,
            "plots": [str(p) for p in plots],
        }
    )
    return out


SENSITIVITY = Command(
    name="sensitivity",
    help="scaled sensitivity analysis and identifiability of the stiffness",
    description=_SENSITIVITY_DESCRIPTION,
    epilog=_SENSITIVITY_EPILOG,
    add_arguments=_add_sensitivity_arguments,
    run=_run_sensitivity,
)

#: The commands of this module, in the order of `ladder-fast --help`.
COMMANDS = (IDENTIFY, SENSITIVITY)

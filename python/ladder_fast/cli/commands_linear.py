"""The `linearize` subcommand of `ladder-fast` (INTERFACE.md): state-space models for control."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from ..io.vehicles import find_vehicle
from ..names import OUTRIGGERS, PARAM_NAMES
from .framework import (
    Command,
    Context,
    InputError,
    import_sim,
    load_params_file,
    load_vehicle,
    params_vector,
    parse_pose,
)

__all__ = ["LINEARIZE"]

_DESCRIPTION = """\
The model linearised about the static equilibrium of one ladder pose, on that equilibrium's
contact branch (a lifted outrigger has no ground spring): x' = A x + B u, y = C x + D u, every
quantity a deviation from the equilibrium. A, B, C, D come from the generated Jacobians of the
equations of motion and the outputs (exact, no finite differences).

Without --with-mode: states the 26 of MODEL.md (q: dbeta_RR..FL, phi1..4, psi1..4, z1, then
their rates NAME_dot), inputs the load on the swing bearing Fz (N), Mx, My (N m) (MODEL.md
sec. 6), outputs the 16 of sec. 5 (FO_*, FW_* in N, phi*, psi* in rad).
With --with-mode: the elevation drive and the ladder's first bending mode (MODEL.md sec. 7) are
added (states alpha, alpha_dot, eta, eta_dot), the input is the elevation-rate command
alpha_rate_cmd (rad/s) and the strain gauge ladder_strain (um/m) is a 17th output. The
coupling is one-way (the paper's, default) or two-way (--coupling; the fixed-base ladder
frequency calibrated so that the coupled ladder mode has the vehicle file's frequency).
alpha integrates the command, so A has an eigenvalue 0 there (no DC gain).

The modes of A are listed as 'ladder-fast modes' gives them. An equilibrium within 0.01 N of
a contact switch (an outrigger's force, or for a lifted one the force that would close its
gap) is linearised but flagged in "notes" ("grazing contact at FL: the linear model holds on
one side only").

--out MODEL.npz (numpy) or MODEL.mat (MATLAB, scipy.io.savemat) writes A, B, C, D, states,
inputs, outputs (cell arrays in MATLAB), contact, x0, u0, y0 (operating point), pose, Ts (0 =
continuous; --dt DT: the zero-order-hold discretisation at DT s) and notes. In Python:
ladder_fast.linearize(vehicle, pose) and LinearModel.to_control() (python-control).
"""

_EPILOG = """\
examples:
  ladder-fast linearize --vehicle alpha --pose 90,45,24,0 --json -
  ladder-fast linearize --vehicle alpha --pose 90,45,24,0 --out chassis.mat
  ladder-fast linearize --vehicle alpha --pose 90,45,24,90 --with-mode --out ladder.npz --dt 0.01
  ladder-fast linearize --vehicle alpha --pose 90,45,24,90 --with-mode --plots figs   # Bode plots

  MATLAB:  m = load('chassis.mat'); sys = ss(m.A, m.B, m.C, m.D, 'StateName', m.states, ...
           'InputName', m.inputs, 'OutputName', m.outputs);

JSON keys: command, version, vehicle, wall_s, A, B, C, D (row lists), states, inputs, outputs
(names), contact ({RR, RL, FR, FL}: in contact), modes (ascending: {freq_hz, damping_ratio,
natural_freq_hz, shape}), overdamped (real eigenvalues, 1/s), with_mode, coupling,
ladder_freq_hz, sample_time (null: continuous), pose ({theta_deg, alpha_deg, L, payload}),
x0, u0, y0, notes, zeros ({input: {output: [[re, im], ...]}}: the transmission zeros in 1/s
of each channel of the continuous model, Im >= 0; a non-minimal realisation, so the zeros
include the modes a channel cannot see, e.g. alpha's 0), out, plots, params.
--plots DIR: per input bode_INPUT.png (gain and phase to the outrigger and tyre forces, the
inclinations and with the mode the strain gauge) and bode_INPUT.csv (freq_hz, then NAME_gain
and NAME_phase_deg per output), of the continuous model, 0.01 .. 200 Hz.
"""


def _add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--pose",
        metavar="THETA_DEG,ALPHA_DEG,L,PAYLOAD",
        help="ladder pose (required): swing angle and elevation in degrees, length in m, payload "
        "in kg",
    )
    p.add_argument("--params", metavar="P.json", help="stiffness parameters (default: nominal)")
    p.add_argument(
        "--with-mode",
        action="store_true",
        help="add the elevation drive and the ladder mode; input: the elevation-rate command",
    )
    p.add_argument(
        "--coupling",
        choices=("one-way", "two-way"),
        default="one-way",
        help="with --with-mode: how the ladder mode and the chassis interact (default one-way)",
    )
    p.add_argument("--out", metavar="MODEL.npz|MODEL.mat", help="write the model to a file")
    p.add_argument(
        "--dt",
        type=float,
        metavar="S",
        help="discretise (zero-order hold) at this sample time (s) for --out and the JSON",
    )


def _run(ctx: Context) -> dict[str, Any]:
    from ..dynamics.linear_models import SUFFIXES, linearize, linearize_json, write_bode
    from ..dynamics.modes import PoseError

    args = ctx.args
    if not args.vehicle:
        raise InputError("linearize needs --vehicle PATH (or a bundled name, e.g. alpha)")
    if not args.pose:
        raise InputError("linearize needs --pose THETA_DEG,ALPHA_DEG,L,PAYLOAD, e.g. 90,45,24,0")
    if args.out and Path(args.out).suffix.lower() not in SUFFIXES:
        raise InputError(
            f"--out {args.out}: unknown suffix {Path(args.out).suffix or '(none)'!r}; expected "
            "MODEL.npz or MODEL.mat"
        )
    if args.dt is not None and not args.dt > 0:
        raise InputError(f"--dt {args.dt:g}: the sample time must be > 0 s")
    if args.out:
        out = Path(args.out)
        if out.is_dir():
            raise InputError(f"--out {out}: is a directory, expected a file name")
        if not (out.parent if str(out.parent) else Path(".")).is_dir():
            raise InputError(f"--out {out}: folder {out.parent} does not exist")
    vehicle_path = find_vehicle(args.vehicle)
    overrides = load_params_file(args.params) if args.params else {}
    pose = parse_pose(args.pose)
    sim = import_sim()
    vehicle = load_vehicle(sim, vehicle_path)
    p = params_vector(vehicle, overrides)
    try:
        model = linearize(vehicle, pose, p, with_mode=args.with_mode, coupling=args.coupling)
    except PoseError as exc:
        raise InputError(f"--pose {args.pose}: {exc}") from None
    continuous = model
    if args.dt is not None:
        model = model.discretize(args.dt)
    if args.out:
        model.save(args.out, "--out")
    plots = write_bode(continuous, args.plots) if args.plots else []

    theta, alpha, length, payload = model.pose
    lifted = [k for k, v in zip(OUTRIGGERS, model.contact, strict=True) if not v]
    ctx.say(
        f"linearize: vehicle {vehicle.name} ({vehicle_path}), pose theta {math.degrees(theta):g} "
        f"deg, alpha {math.degrees(alpha):g} deg, L {length:g} m, payload {payload:g} kg; "
        + (f"lifted: {', '.join(lifted)}" if lifted else "all outriggers loaded")
    )
    kind = f"discrete, dt = {model.sample_time:g} s" if model.sample_time else "continuous"
    if args.with_mode:
        kind += f", ladder mode {model.coupling}, {model.ladder_freq_hz:.4f} Hz"
    ctx.say(
        f"{len(model.states)} states, inputs {', '.join(model.inputs)}, {len(model.outputs)} "
        f"outputs ({kind})"
    )
    ctx.say(f"{'#':>3} {'freq (Hz)':>10} {'damping':>8}  dominant coordinates")
    for i, m in enumerate(model.modes):
        dom = ", ".join(f"{k} {m.shape[k]:+.2f}" for k in m.dominant(3))
        ctx.say(f"{i + 1:>3} {m.freq_hz:>10.3f} {m.damping_ratio:>8.4f}  {dom}")
    if model.overdamped:
        ctx.say(
            "overdamped (real eigenvalues, 1/s): " + ", ".join(f"{v:.4g}" for v in model.overdamped)
        )
    for note in model.notes:
        ctx.say(f"note: {note}")
    if args.out:
        ctx.say(f"model: {args.out}")
    for path in plots:
        ctx.say(f"plot: {path}")
    return {
        "vehicle": vehicle.name,
        "vehicle_file": str(vehicle_path),
        **linearize_json(model, continuous),
        "out": args.out,
        "plots": [str(x) for x in plots],
        "params": dict(zip(PARAM_NAMES, p.tolist(), strict=True)),
        "params_file": args.params,
    }


LINEARIZE = Command(
    name="linearize",
    help="state-space model (A, B, C, D) about a pose's static equilibrium",
    description=_DESCRIPTION,
    epilog=_EPILOG,
    add_arguments=_add_arguments,
    run=_run,
)

#: The commands of this module, in the order of `ladder-fast --help`.
COMMANDS = (LINEARIZE,)

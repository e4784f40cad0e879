"""The `impulse` and `modes` subcommands of `ladder-fast` (INTERFACE.md)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from ..io.vehicles import find_vehicle
from ..names import OUTRIGGERS, PARAM_NAMES, Q_NAMES
from .framework import (
    Command,
    Context,
    InputError,
    import_sim,
    load_params_file,
    load_recording_arg,
    load_vehicle,
    params_vector,
    parse_pose,
)

__all__ = ["IMPULSE", "MODES"]


# ---------------------------------------------------------------------------------------------
# impulse

_IMPULSE_DESCRIPTION = """\
Simulate an impulse test (the paper's sec. 5: theta fixed, the elevation driven at its maximum
rate for a moment, then free oscillation) and compare it with the recording.

The simulation starts from the static equilibrium at the first row. The elevation drive
tau_e alphaddot + alphadot = alpha_rate_cmd (each row's command held until the next) moves the
ladder; its first vertical bending mode (frequency and damping ratio from the vehicle file's
[ladder], at the test's length) is excited by -L alphaddot, and the load on the swing bearing
is the static load at alpha(t) plus the mode's increments (MODEL.md sec. 7). Coupling: one-way
(default, the paper's: the exact load history tabulated and fed to the chassis integrator) or
two-way (the mode as extra states of the integrator, the swing bearing's heave and rotation
feeding back; the fixed-base ladder frequency is calibrated so that the coupled ladder mode
has the vehicle file's frequency). --no-mode: the static load at the driven alpha(t) only.
The other variant (without / with the mode) is run too and shown for comparison.

Sampling: every channel is compared only at the rows that hold a reading for it, with the
model read through the sensor model (plate weight on the outrigger scales, scales never below
0). The scales sample every 1.2 s, far below the Nyquist rate of the ladder oscillation
(~0.8 Hz): in their samples it appears aliased (at ~0.05 Hz), so nothing is interpolated.

Per channel (definitions, also in the JSON under "definitions"):
  t_exc = first row with a non-zero alpha_rate_cmd; t_stop = the command's last change.
  steady state c: least-squares fit c + exp(-zeta w s) (a cos(w_d s) + b sin(w_d s)),
    s = t - t_stop, to the samples after t_stop (w, zeta: the ladder mode of the vehicle
    file), on measured and simulated samples alike;
  offset error (%)    = 100 (c_sim - c_meas) / |c_meas|   (the steady-state offset error);
  largest amplitude A = max |v - c| over the samples after t_exc (channels sampled faster
    than 0.1 s after a 0.1 s moving average);
  amplitude error (%) = 100 (A_sim - A_meas) / A_meas      (the largest-amplitude error).
  A percentage is null where the measured value is below 3 noise levels of the channel.
"""

_IMPULSE_EPILOG = """\
examples:
  ladder-fast impulse alpha_impulse_mode                       # bundled recording
  ladder-fast impulse runs/impulse_07.csv.gz --params identified.json --plots figs
  ladder-fast impulse alpha_impulse_mode --no-mode --json -    # the static-load model

JSON keys: command, version, vehicle, wall_s, recording, with_mode, coupling, offset_err_pct
and amplitude_err_pct ({channel: percent}, channels FO_* FW_* phi* psi* ladder_strain),
steady_state and largest_amplitude ({channel: {meas, sim}}), rms_residual, noise, sampling
({channel: {period_s, nyquist_hz, ladder_alias_hz}}), residual_peak ({channel: {freq_hz,
amplitude, at_ladder_freq}}), ladder_freq_hz, t_excitation, t_drive_stop, events, alternative
(the other variant's with_mode, offset_err_pct, amplitude_err_pct, rms_residual,
residual_peak), notes, definitions, params, plots.
"""


def _add_impulse_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "recording",
        metavar="RECORDING",
        help="an impulse recording: NAME.csv, NAME.csv.gz or NAME.json, or a bundled name",
    )
    p.add_argument("--params", metavar="P.json", help="stiffness parameters (default: nominal)")
    p.add_argument(
        "--no-mode",
        action="store_true",
        help="without the ladder mode: the static load at the driven elevation alpha(t)",
    )
    p.add_argument(
        "--coupling",
        choices=("one-way", "two-way"),
        default="one-way",
        help="how the ladder mode and the chassis interact (default one-way, the paper's)",
    )


def _fmt_pct(v: float | None) -> str:
    return "      -" if v is None else f"{v:+7.2f}"


def _fmt_val(ch: str, v: float) -> str:
    if ch.startswith("F"):
        return f"{v:10.1f} N  "
    if ch == "ladder_strain":
        return f"{v:10.2f} um/m"
    return f"{v * 1e3:10.4f} mrad"


def _run_impulse(ctx: Context) -> dict[str, Any]:
    from ..dynamics.impulse import (
        check_impulse_recording,
        impulse_alternative,
        impulse_json,
        impulse_test,
        plot_impulse,
    )

    args = ctx.args
    rec = load_recording_arg(args.recording)
    check_impulse_recording(rec)  # before any native work: a sweep recording is bad input
    vehicle_path = find_vehicle(
        args.vehicle,
        name=rec.vehicle,
        recording_path=rec.path,
        source=f"{rec.sidecar_path} key 'vehicle'",
    )
    overrides = load_params_file(args.params) if args.params else {}
    with_mode = not args.no_mode
    with ctx.progress(total=3, desc=f"impulse {rec.name}", unit="run") as bar:
        bar.stage("loading the vehicle")
        sim = import_sim()
        vehicle = load_vehicle(sim, vehicle_path)
        p = params_vector(vehicle, overrides)
        check_impulse_recording(rec, vehicle)
        bar.update()
        bar.stage("with the ladder mode" if with_mode else "without the ladder mode")
        main = impulse_test(vehicle, rec, p, with_mode=with_mode, coupling=args.coupling)
        bar.update()
        bar.stage("the other variant")
        other = impulse_alternative(vehicle, rec, p, main)
        bar.update()
    plots: list[Path] = []
    if args.plots:
        pair = [main, other] if with_mode else [other, main]
        plots = plot_impulse(args.plots, rec, pair)

    variant = "with the ladder mode" if with_mode else "without the ladder mode (--no-mode)"
    if with_mode:
        variant += f", {main.coupling} coupling"
    ctx.say(
        f"impulse: {rec.name} on vehicle {vehicle.name} ({vehicle_path}), {variant}, "
        + (f"params from {args.params}" if args.params else "nominal stiffness")
    )
    ctx.say(
        f"ladder mode {main.ladder_freq_hz:.4f} Hz at L = {rec.L[0]:g} m; excitation "
        f"{main.t_excitation:g} .. {main.t_drive_stop:g} s; {len(main.run.events)} contact events"
    )
    for note in main.notes:
        ctx.say(f"note: {note}")
    ctx.say(
        f"{'channel':<14}{'steady meas':>16}{'steady sim':>16}{'offset %':>9}"
        f"{'ampl meas':>16}{'ampl sim':>16}{'ampl %':>9}{'  (other: off %, ampl %)'}"
    )
    for ch, m in main.metrics.items():
        o = other.metrics.get(ch)
        alt = f"  ({_fmt_pct(o.offset_err_pct)}, {_fmt_pct(o.amplitude_err_pct)})" if o else ""
        ctx.say(
            f"{ch:<14}{_fmt_val(ch, m.steady_meas):>16}{_fmt_val(ch, m.steady_sim):>16}"
            f"{_fmt_pct(m.offset_err_pct):>9}{_fmt_val(ch, m.amp_meas):>16}"
            f"{_fmt_val(ch, m.amp_sim):>16}{_fmt_pct(m.amplitude_err_pct):>9}{alt}"
        )
    for res in (main, other):
        pm = res.metrics.get("phi1")
        # the peak, its amplitude and the value at the ladder frequency are found together
        if (
            pm is not None
            and pm.residual_peak_hz is not None
            and pm.residual_peak_amplitude is not None
            and pm.residual_at_ladder is not None
        ):
            label = "with mode" if res.with_mode else "without mode"
            ctx.say(
                f"residual phi1 ({label}): spectral peak at {pm.residual_peak_hz:.3f} Hz, "
                f"amplitude {pm.residual_peak_amplitude * 1e3:.4f} mrad; at the ladder frequency "
                f"{pm.residual_at_ladder * 1e3:.4f} mrad"
            )
    for path in plots:
        ctx.say(f"plot: {path}")

    out = {
        "vehicle": vehicle.name,
        "recording": rec.name,
        "vehicle_file": str(vehicle_path),
        **impulse_json(main, other),
        "params": dict(zip(PARAM_NAMES, p.tolist(), strict=True)),
        "params_file": args.params,
        "plots": [str(x) for x in plots],
    }
    return out


IMPULSE = Command(
    name="impulse",
    help="simulate an impulse test with the ladder mode and compare with the recording",
    description=_IMPULSE_DESCRIPTION,
    epilog=_IMPULSE_EPILOG,
    add_arguments=_add_impulse_arguments,
    run=_run_impulse,
)


# ---------------------------------------------------------------------------------------------
# modes

_MODES_DESCRIPTION = """\
Modal analysis of the chassis linearised at the static equilibrium of one ladder pose:
M qdd + D qd + K q = 0 with M = M(q0), K = -dr/dq, D = -dr/dqd at the equilibrium q0 and its
contact flags (a lifted outrigger has no ground spring). The eigenvalues lambda of the
state-space matrix [[0, I], [-M^-1 K, -M^-1 D]] give each mode's frequency
f = Im(lambda) / 2 pi (damped; what a free decay oscillates at), its damping ratio
-Re(lambda) / |lambda| and its shape over the 13 coordinates (normalised so the largest entry,
in the coordinates' own units m or rad, is 1). Also printed: the ladder set's first bending
frequency at that length (vehicle file: f_ref (L_ref / L)^exponent) and the ratio of the lowest
chassis frequency to it (the paper finds about ten). --coupled also solves the chassis with the
ladder mode attached (two-way coupling, 14 coordinates).

Default pose: theta 90 deg, alpha 45 deg, L midway in the vehicle's length range, no payload.
"""

_MODES_EPILOG = """\
examples:
  ladder-fast modes --vehicle alpha
  ladder-fast modes --vehicle alpha --pose 90,45,24,90 --params identified.json --json -
  ladder-fast modes --vehicle alpha --pose 0,60,30,180 --coupled

JSON keys: command, version, vehicle, wall_s, modes (ascending: {freq_hz, damping_ratio,
natural_freq_hz, shape: {q_name: value}}), ladder_freq_hz, ratio_lowest_chassis_to_ladder, pose
({theta_deg, alpha_deg, L, payload}), contact ({RR, RL, FR, FL}: in contact), q0, overdamped
(real eigenvalues, 1/s), coupled (with --coupled: modes and coupled_ladder_freq_hz), params.
"""


def _add_modes_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--pose",
        metavar="THETA_DEG,ALPHA_DEG,L,PAYLOAD",
        help="ladder pose: swing angle and elevation in degrees, length in m, payload in kg "
        "(default 90,45,<mid length>,0)",
    )
    p.add_argument("--params", metavar="P.json", help="stiffness parameters (default: nominal)")
    p.add_argument(
        "--coupled", action="store_true", help="also the modes with the ladder mode attached"
    )


def _run_modes(ctx: Context) -> dict[str, Any]:
    from ..dynamics.linear_models import mode_json
    from ..dynamics.modes import PoseError, default_pose, modal_analysis

    args = ctx.args
    if not args.vehicle:
        raise InputError("modes needs --vehicle PATH (or a bundled name, e.g. alpha)")
    vehicle_path = find_vehicle(args.vehicle)
    overrides = load_params_file(args.params) if args.params else {}
    pose_arg = parse_pose(args.pose) if args.pose else None
    sim = import_sim()
    vehicle = load_vehicle(sim, vehicle_path)
    p = params_vector(vehicle, overrides)
    pose = pose_arg or default_pose(vehicle)
    try:
        res = modal_analysis(vehicle, pose, p=p, coupled=args.coupled)
    except PoseError as exc:
        raise InputError(f"--pose {args.pose or '(default)'}: {exc}") from None

    theta, alpha, length, payload = res.pose
    contact = dict(zip(OUTRIGGERS, res.contact, strict=True))
    lifted = [k for k, v in contact.items() if not v]
    ctx.say(
        f"modes: vehicle {vehicle.name} ({vehicle_path}), pose theta {math.degrees(theta):g} deg, "
        f"alpha {math.degrees(alpha):g} deg, L {length:g} m, payload {payload:g} kg; "
        + (f"lifted: {', '.join(lifted)}" if lifted else "all outriggers loaded")
    )
    ctx.say(f"{'#':>3} {'freq (Hz)':>10} {'damping':>8}  dominant coordinates")
    for i, m in enumerate(res.modes):
        dom = ", ".join(f"{k} {m.shape[k]:+.2f}" for k in m.dominant(3))
        ctx.say(f"{i + 1:>3} {m.freq_hz:>10.3f} {m.damping_ratio:>8.4f}  {dom}")
    if res.overdamped:
        ctx.say(
            f"overdamped (real eigenvalues, 1/s): {', '.join(f'{v:.4g}' for v in res.overdamped)}"
        )
    ctx.say(
        f"ladder mode {res.ladder_freq_hz:.4f} Hz; lowest chassis mode {res.modes[0].freq_hz:.3f} "
        f"Hz = {res.ratio_lowest_chassis_to_ladder:.2f} x the ladder's (the paper: about 10)"
    )
    out = {
        "vehicle": vehicle.name,
        "vehicle_file": str(vehicle_path),
        "modes": [mode_json(m) for m in res.modes],
        "ladder_freq_hz": res.ladder_freq_hz,
        "ratio_lowest_chassis_to_ladder": res.ratio_lowest_chassis_to_ladder,
        "pose": {
            "theta_deg": math.degrees(theta),
            "alpha_deg": math.degrees(alpha),
            "L": length,
            "payload": payload,
        },
        "contact": contact,
        "q0": dict(zip(Q_NAMES, [float(v) for v in res.q0], strict=True)),
        "overdamped": res.overdamped,
        "params": dict(zip(PARAM_NAMES, p.tolist(), strict=True)),
        "params_file": args.params,
    }
    if res.coupled is not None:
        ctx.say(
            f"coupled (ladder mode attached, two-way): ladder-like mode at "
            f"{res.coupled_ladder_freq_hz:.4f} Hz (vehicle file {res.ladder_freq_hz:.4f} Hz); "
            f"lowest coupled modes "
            + ", ".join(f"{m.freq_hz:.3f}" for m in res.coupled[:4])
            + " Hz"
        )
        out["coupled"] = {
            "modes": [mode_json(m) for m in res.coupled],
            "coupled_ladder_freq_hz": res.coupled_ladder_freq_hz,
        }
    return out


MODES = Command(
    name="modes",
    help="eigenfrequencies, damping ratios and mode shapes of the linearised chassis",
    description=_MODES_DESCRIPTION,
    epilog=_MODES_EPILOG,
    add_arguments=_add_modes_arguments,
    run=_run_modes,
)

#: The commands of this module, in the order of `ladder-fast --help`.
COMMANDS = (IMPULSE, MODES)

"""The impulse test (paper sec. 5): simulate a recording, compare it at the sample instants."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..io.io_safe import save_figure
from ..io.recording import Recording, RecordingError
from ..io.sensors import (
    DEFAULT_STRAIN_NOISE,
    STRAIN_RESOLUTION,
    noise_by_channel,
    noise_level,
    sensor_view,
)
from ..model.sim import Stiffness, Vehicle
from ..names import SCALE_CHANNELS, SENSOR_CHANNELS
from .ladder_mode import (
    LadderRun,
    command_changes,
    elevation_command,
    mode_frequency_hz,
    recording_pose,
    simulate_recording,
)
from .modes import check_pose

__all__ = [
    "AMPLITUDE_SMOOTHING_S",
    "CHANNELS",
    "DEFINITIONS",
    "ChannelMetrics",
    "ImpulseComparison",
    "aliased_frequency",
    "check_impulse_recording",
    "impulse_alternative",
    "impulse_json",
    "impulse_test",
    "largest_amplitude",
    "plot_impulse",
    "residual_spectrum",
    "steady_state_fit",
]

#: Every compared channel: the 16 sensors of MODEL.md sec. 8 and the ladder strain gauge.
CHANNELS = SENSOR_CHANNELS + ("ladder_strain",)
#: The moving average (s) applied to densely sampled channels before taking the largest
#: amplitude, so that one noise spike does not set it (5 samples at 50 Hz; the ladder
#: oscillation loses < 1 % through it). Channels sampled slower are used as sampled.
AMPLITUDE_SMOOTHING_S = 0.1
#: Relative errors are only reported where the measured quantity exceeds this many noise levels.
MIN_SIGNAL_TO_NOISE = 3.0
#: Spacing (s) of the simulated trajectory kept for plots and for the continuous peaks.
DENSE_DT = 0.01

DEFINITIONS = {
    "sample_instants": "each channel is compared only at the recording's rows that hold a value "
    "for it (scales every scale period, e.g. 1.2 s; inclinometers and strain gauge every logged "
    "tick), with the model read through the sensor model of MODEL.md sec. 8 (plate weight on the "
    "outrigger scales, scales never below 0; no noise, no rounding)",
    "t_excitation": "time of the first row whose alpha_rate_cmd is not 0",
    "t_drive_stop": "time of the last change of alpha_rate_cmd (the command back at 0)",
    "steady_state": "c of the least-squares fit v(t) = c + exp(-zeta w (t - t_drive_stop)) "
    "(a cos(w_d (t - t_drive_stop)) + b sin(w_d (t - t_drive_stop))) to the channel's samples "
    "with t >= t_drive_stop, w = 2 pi f_ladder, w_d = w sqrt(1 - zeta^2) the ladder mode of the "
    "vehicle file at the test's length; the same fit on measured and simulated samples (it "
    "removes the decaying oscillation, aliased or not, which a plain mean would not)",
    "offset_err_pct": "100 (c_sim - c_meas) / |c_meas|: the steady-state offset error; null "
    "when |c_meas| is below 3 noise levels of the channel",
    "largest_amplitude": "max over samples with t >= t_excitation of |v - c| (the largest "
    "excursion from the channel's own steady state), after a 0.1 s centred moving average on "
    "channels sampled faster than 0.1 s",
    "amplitude_err_pct": "100 (A_sim - A_meas) / A_meas: the largest-amplitude error; null when "
    "A_meas is below 3 noise levels",
}


@dataclass
class ChannelMetrics:
    """The comparison of one channel (units: N, rad or um/m)."""

    channel: str
    samples: int
    period_s: float
    steady_meas: float
    steady_sim: float
    offset_err_pct: float | None
    amp_meas: float
    amp_sim: float
    amplitude_err_pct: float | None
    rms_residual: float
    noise: float
    #: The simulated channel's largest excursion over the dense trajectory (between samples too).
    amp_sim_continuous: float
    #: The ladder frequency as this channel's sampling shows it (Hz; = f_ladder when resolved).
    ladder_alias_hz: float
    #: The residual's spectral peak (Hz) and its amplitude, for densely sampled channels.
    residual_peak_hz: float | None = None
    residual_peak_amplitude: float | None = None
    #: Amplitude of the residual at the ladder frequency (least-squares sine fit).
    residual_at_ladder: float | None = None


@dataclass
class ImpulseComparison:
    """One simulation of an impulse recording compared with it."""

    recording: str
    with_mode: bool
    coupling: str
    ladder_freq_hz: float
    t_excitation: float
    t_drive_stop: float
    metrics: dict[str, ChannelMetrics]
    run: LadderRun
    #: Row indices of the recording in run.t (the rest of run.t is the dense grid).
    rows: np.ndarray
    #: Model as the sensors see it at every time of run.t: (m, 17) = 16 sensors + strain.
    view: np.ndarray
    notes: list[str] = field(default_factory=list)

    def offset_err_pct(self) -> dict[str, float | None]:
        return {k: m.offset_err_pct for k, m in self.metrics.items()}

    def amplitude_err_pct(self) -> dict[str, float | None]:
        return {k: m.amplitude_err_pct for k, m in self.metrics.items()}

    def to_json(self) -> dict[str, Any]:
        """The variant and its errors as `ladder-fast impulse` writes them (also under
        "alternative"): with_mode, coupling, the percentages to 4 significant digits (null where
        not reported), rms_residual and the residual's spectral peak of the dense channels."""
        m = self.metrics
        return {
            "with_mode": self.with_mode,
            "coupling": self.coupling,
            "offset_err_pct": {k: _rounded(v.offset_err_pct) for k, v in m.items()},
            "amplitude_err_pct": {k: _rounded(v.amplitude_err_pct) for k, v in m.items()},
            "rms_residual": {k: v.rms_residual for k, v in m.items()},
            "residual_peak": {
                k: {
                    "freq_hz": v.residual_peak_hz,
                    "amplitude": v.residual_peak_amplitude,
                    "at_ladder_freq": v.residual_at_ladder,
                }
                for k, v in m.items()
                if v.residual_peak_hz is not None
            },
        }


def _rounded(v: float | None, digits: int = 4) -> float | None:
    if v is None or not math.isfinite(v):
        return None
    return float(f"{v:.{digits}g}")


def check_impulse_recording(rec: Recording, vehicle: Vehicle | None = None) -> None:
    """RecordingError unless `rec` is an impulse test: sidecar test "impulse", an elevation
    command that is not 0 somewhere, theta, L and payload constant, the pose within the
    vehicle's ladder range."""
    where = rec.sidecar_path or rec.path or rec.name
    if rec.test != "impulse":
        raise RecordingError(
            f"{where}: key 'test' is {rec.test!r}: the impulse comparison needs an impulse "
            'recording (test "impulse": an elevation command, then free oscillation)'
        )
    rate = np.asarray(rec.alpha_rate_cmd, dtype=np.float64)
    if not np.any(rate != 0):
        raise RecordingError(
            f"{rec.path or rec.name}: column 'alpha_rate_cmd' is 0 in every row: no elevation "
            "command, nothing excites the ladder"
        )
    pose = recording_pose(rec)
    if vehicle is not None:
        for r in (0, len(rec) - 1):
            try:
                check_pose(vehicle, (pose.theta, float(rec.alpha[r]), pose.length, pose.payload))
            except ValueError as exc:
                raise RecordingError(f"{rec.path or rec.name}: row {r + 1}: {exc}") from None


def aliased_frequency(freq_hz: float, period_s: float) -> float:
    """The frequency (Hz) a sine of freq_hz shows when sampled every period_s (folded into
    [0, Nyquist])."""
    fs = 1.0 / period_s
    return float(abs(freq_hz - round(freq_hz / fs) * fs))


def steady_state_fit(
    t: np.ndarray, v: np.ndarray, t_start: float, freq_hz: float, zeta: float
) -> float:
    """c of the least-squares fit c + e^(-zeta w s) (a cos(w_d s) + b sin(w_d s)), s = t - t_start,
    over the samples with t >= t_start (DEFINITIONS["steady_state"]); the plain mean when fewer
    than 4 samples remain."""
    t = np.asarray(t, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    keep = t >= t_start - 1e-9
    t, v = t[keep], v[keep]
    if len(t) == 0:
        return float("nan")
    if len(t) < 4:
        return float(np.mean(v))
    w = 2 * math.pi * freq_hz
    wd = w * math.sqrt(max(1.0 - zeta * zeta, 0.0))
    s = t - t_start
    env = np.exp(-zeta * w * s)
    a = np.column_stack([np.ones_like(s), env * np.cos(wd * s), env * np.sin(wd * s)])
    coef, *_ = np.linalg.lstsq(a, v, rcond=None)
    return float(coef[0])


def _moving_average(v: np.ndarray, n: int) -> np.ndarray:
    if n <= 1 or len(v) < n:
        return v
    c = np.cumsum(np.concatenate([[0.0], v]))
    out = v.copy()
    h = n // 2
    out[h : len(v) - h] = (c[n:] - c[:-n]) / n
    return out


def largest_amplitude(
    t: np.ndarray, v: np.ndarray, c: float, t_start: float, period_s: float
) -> float:
    """max |v - c| over the samples with t >= t_start, after a centred moving average of
    AMPLITUDE_SMOOTHING_S on channels sampled faster than that (DEFINITIONS)."""
    n = int(round(AMPLITUDE_SMOOTHING_S / period_s)) if period_s > 0 else 1
    n = n + 1 if n > 1 and n % 2 == 0 else n
    vs = _moving_average(np.asarray(v, dtype=np.float64), n)
    keep = np.asarray(t) >= t_start - 1e-9
    return float(np.max(np.abs(vs[keep] - c))) if np.any(keep) else float("nan")


def residual_spectrum(
    t: np.ndarray, r: np.ndarray, f_min: float = 0.1, pad: int = 8
) -> tuple[np.ndarray, np.ndarray]:
    """Amplitude spectrum (frequencies Hz, amplitudes) of an evenly sampled residual: mean
    removed, Hann window, zero-padded `pad` times; a steady sine of amplitude A shows ~A."""
    t = np.asarray(t, dtype=np.float64)
    r = np.asarray(r, dtype=np.float64) - np.mean(r)
    dt = float(np.median(np.diff(t)))
    win = np.hanning(len(r))
    spec = np.fft.rfft(r * win, n=pad * len(r))
    f = np.fft.rfftfreq(pad * len(r), dt)
    amp = 2.0 * np.abs(spec) / np.sum(win)
    keep = f >= f_min
    return f[keep], amp[keep]


def _sine_amplitude(t: np.ndarray, r: np.ndarray, freq_hz: float) -> float:
    w = 2 * math.pi * freq_hz
    a = np.column_stack([np.ones_like(t), np.cos(w * t), np.sin(w * t)])
    coef, *_ = np.linalg.lstsq(a, r, rcond=None)
    return float(math.hypot(coef[1], coef[2]))


def _noise_levels(rec: Recording, vehicle: Vehicle) -> dict[str, float]:
    sensors = rec.sensors.with_vehicle_noise(vehicle.sensors, where=str(vehicle.path))
    out = noise_by_channel(sensors)
    out["ladder_strain"] = noise_level(
        sensors.strain_noise or DEFAULT_STRAIN_NOISE, STRAIN_RESOLUTION
    )
    return out


def _measured(rec: Recording) -> np.ndarray:
    return np.column_stack([rec.y, np.asarray(rec.ladder_strain, dtype=np.float64)])


def _pct(num: float, den: float, floor: float) -> float | None:
    if not (math.isfinite(num) and math.isfinite(den)) or abs(den) <= floor:
        return None
    return float(100.0 * num / abs(den))


def impulse_test(
    vehicle: Vehicle,
    rec: Recording,
    p: Stiffness = None,
    *,
    with_mode: bool = True,
    coupling: str = "one-way",
    dense_dt: float = DENSE_DT,
    **sim_options: Any,
) -> ImpulseComparison:
    """Simulate the impulse recording `rec` from the static equilibrium at its first row (the
    elevation drive from its alpha_rate_cmd, the ladder mode one- or two-way coupled, or
    without the mode) and compare every channel at its sample instants (DEFINITIONS)."""
    check_impulse_recording(rec, vehicle)
    pose = recording_pose(rec)
    t_cmd, rate = elevation_command(rec)
    changes = command_changes(t_cmd, rate)
    t_exc = float(changes[0])
    t_stop = float(changes[-1])
    f_l = mode_frequency_hz(vehicle, pose.length)
    zeta = float(vehicle.ladder["mode_damping_ratio"])
    t = np.asarray(rec.t, dtype=np.float64)
    dense = t[0] + dense_dt * np.arange(int(np.floor((t[-1] - t[0]) / dense_dt + 1e-9)) + 1)
    t_out = np.union1d(t, dense)
    rows = np.searchsorted(t_out, t)
    run = simulate_recording(
        vehicle, rec, t_out, with_mode=with_mode, coupling=coupling, p=p, **sim_options
    )
    view = np.column_stack(
        [sensor_view(run.y, rec.sensors), run.strain if with_mode else 0 * run.strain]
    )
    meas = _measured(rec)
    noise = _noise_levels(rec, vehicle)
    metrics: dict[str, ChannelMetrics] = {}
    for i, ch in enumerate(CHANNELS):
        have = ~np.isnan(meas[:, i])
        if not np.any(have):
            continue
        ts, m = t[have], meas[have, i]
        s = view[rows[have], i]
        period = float(np.median(np.diff(ts))) if len(ts) > 1 else float("nan")
        c_m = steady_state_fit(ts, m, t_stop, f_l, zeta)
        c_s = steady_state_fit(ts, s, t_stop, f_l, zeta)
        a_m = largest_amplitude(ts, m, c_m, t_exc, period)
        a_s = largest_amplitude(ts, s, c_s, t_exc, period)
        after = t_out >= t_exc - 1e-9
        a_cont = float(np.max(np.abs(view[after, i] - c_s)))
        floor = MIN_SIGNAL_TO_NOISE * noise[ch]
        cm = ChannelMetrics(
            channel=ch,
            samples=int(have.sum()),
            period_s=period,
            steady_meas=c_m,
            steady_sim=c_s,
            offset_err_pct=_pct(c_s - c_m, c_m, floor),
            amp_meas=a_m,
            amp_sim=a_s,
            amplitude_err_pct=_pct(a_s - a_m, a_m, floor),
            rms_residual=float(np.sqrt(np.mean((m - s) ** 2))),
            noise=noise[ch],
            amp_sim_continuous=a_cont,
            ladder_alias_hz=aliased_frequency(f_l, period) if period > 0 else float("nan"),
        )
        if period <= 0.1:
            post = ts >= t_exc
            if np.count_nonzero(post) >= 16:
                f, amp = residual_spectrum(ts[post], (m - s)[post])
                k = int(np.argmax(amp))
                cm.residual_peak_hz = float(f[k])
                cm.residual_peak_amplitude = float(amp[k])
                cm.residual_at_ladder = _sine_amplitude(ts[post], (m - s)[post], f_l)
        metrics[ch] = cm
    notes = list(run.notes)
    slow = sorted({round(m.period_s, 6) for m in metrics.values() if m.period_s > 1 / (2 * f_l)})
    for per in slow:
        chans = [k for k, m in metrics.items() if round(m.period_s, 6) == per]
        kind = "scales" if set(chans) <= set(SCALE_CHANNELS) else "channels " + ", ".join(chans)
        notes.append(
            f"the {kind} sample every {per:g} s (Nyquist {0.5 / per:.3g} Hz), far below the "
            f"ladder's {f_l:.3f} Hz: its oscillation shows up aliased at "
            f"{aliased_frequency(f_l, per):.3g} Hz, so these channels are compared only at their "
            "sample instants, never interpolated, and their largest amplitude is the largest "
            "one the samples caught"
        )
    return ImpulseComparison(
        recording=rec.name,
        with_mode=with_mode,
        coupling=run.coupling,
        ladder_freq_hz=f_l,
        t_excitation=t_exc,
        t_drive_stop=t_stop,
        metrics=metrics,
        run=run,
        rows=rows,
        view=view,
        notes=notes,
    )


def impulse_alternative(
    vehicle: Vehicle, rec: Recording, p: Stiffness, main: ImpulseComparison
) -> ImpulseComparison:
    """The variant shown beside `main` for comparison: without the ladder mode for a run with
    it, with it (one-way, the paper's coupling) for a run without."""
    return impulse_test(vehicle, rec, p, with_mode=not main.with_mode, coupling="one-way")


def impulse_json(main: ImpulseComparison, other: ImpulseComparison) -> dict[str, Any]:
    """The study's part of the JSON of `ladder-fast impulse` (INTERFACE.md), in its order:
    `main`'s variant and errors, steady states, largest amplitudes, noise, each channel's
    sampling (period, samples, Nyquist frequency, where the ladder frequency aliases to), the
    ladder frequency of the file and of the model, the excitation's times, the contact events,
    the `other` variant under "alternative", the notes and DEFINITIONS."""
    m = main.metrics
    return {
        **main.to_json(),
        "steady_state": {k: {"meas": v.steady_meas, "sim": v.steady_sim} for k, v in m.items()},
        "largest_amplitude": {
            k: {"meas": v.amp_meas, "sim": v.amp_sim, "sim_continuous": v.amp_sim_continuous}
            for k, v in m.items()
        },
        "noise": {k: v.noise for k, v in m.items()},
        "sampling": {
            k: {
                "period_s": v.period_s,
                "samples": v.samples,
                "nyquist_hz": 0.5 / v.period_s if v.period_s > 0 else None,
                "ladder_alias_hz": v.ladder_alias_hz,
            }
            for k, v in m.items()
        },
        "ladder_freq_hz": main.ladder_freq_hz,
        "ladder_model_freq_hz": main.run.freq_hz,
        "t_excitation": main.t_excitation,
        "t_drive_stop": main.t_drive_stop,
        "events": main.run.events,
        "alternative": other.to_json(),
        "notes": main.notes,
        "definitions": DEFINITIONS,
    }


def plot_impulse(
    outdir: str | Path,
    rec: Recording,
    results: list[ImpulseComparison],
    channels: tuple[str, ...] = ("phi1", "FO_RR", "ladder_strain"),
) -> list[Path]:
    """Measured vs simulated channels (with and without the mode, whatever `results` holds) and
    the residual of the first channel with its spectrum. Writes NAME_impulse.png and
    NAME_impulse_residual.png into outdir."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    meas = _measured(rec)
    t = np.asarray(rec.t)
    units = {"F": (1e-3, "kN"), "p": (1e3, "mrad"), "l": (1.0, "um/m")}
    written = []

    fig = Figure(figsize=(10, 2.8 * len(channels)))
    FigureCanvasAgg(fig)
    fig.subplots_adjust(left=0.09, right=0.98, bottom=0.07, top=0.93, hspace=0.35)
    axes = fig.subplots(len(channels), 1, sharex=True)
    for ax, ch in zip(np.atleast_1d(axes), channels, strict=True):
        i = CHANNELS.index(ch)
        scale, unit = units[ch[0]]
        have = ~np.isnan(meas[:, i])
        for k, res in enumerate(results):
            label = "with mode" if res.with_mode else "without mode"
            if res.with_mode and res.coupling == "two-way":
                label += " (two-way)"
            color = f"C{k}"
            ax.plot(res.run.t, res.view[:, i] * scale, "-", lw=1.0, color=color, label=label)
            if have.sum() < 0.2 * len(t):
                ax.plot(
                    t[have],
                    res.view[res.rows[have], i] * scale,
                    "o",
                    mfc="none",
                    ms=6,
                    color=color,
                    label=f"{label} at the sample instants",
                )
        ax.plot(
            t[have],
            meas[have, i] * scale,
            ".",
            ms=4 if have.sum() < 100 else 2,
            color="k",
            label="measured",
        )
        ax.set_ylabel(f"{ch} ({unit})")
        ax.grid(True, lw=0.3)
        ax.legend(loc="best", fontsize="x-small")
    np.atleast_1d(axes)[-1].set_xlabel("t (s)")
    fig.suptitle(f"{rec.name}: impulse test, measured vs simulated")
    path = outdir / f"{rec.name}_impulse.png"
    save_figure(fig, path, dpi=110)
    written.append(path)

    ch = channels[0]
    i = CHANNELS.index(ch)
    scale, unit = units[ch[0]]
    fig = Figure(figsize=(10, 6))
    FigureCanvasAgg(fig)
    fig.subplots_adjust(left=0.09, right=0.98, bottom=0.09, top=0.92, hspace=0.35)
    ax_t, ax_f = fig.subplots(2, 1)
    have = ~np.isnan(meas[:, i])
    for k, res in enumerate(results):
        label = "with mode" if res.with_mode else "without mode"
        r = meas[have, i] - res.view[res.rows[have], i]
        ax_t.plot(t[have], r * scale, "-", lw=0.8, color=f"C{k}", label=label)
        post = t[have] >= res.t_excitation
        if np.count_nonzero(post) >= 16:
            f, amp = residual_spectrum(t[have][post], r[post])
            ax_f.plot(f, amp * scale, "-", lw=1.0, color=f"C{k}", label=label)
    f_l = results[0].ladder_freq_hz
    ax_f.axvline(f_l, color="0.5", ls="--", lw=0.8, label=f"ladder mode {f_l:.3f} Hz")
    ax_f.set_xlim(0, min(5.0, 0.5 / max(float(np.median(np.diff(t[have]))), 1e-9)))
    ax_t.set_ylabel(f"residual {ch} ({unit})")
    ax_t.set_xlabel("t (s)")
    ax_f.set_ylabel(f"amplitude ({unit})")
    ax_f.set_xlabel("frequency (Hz), residual after the excitation")
    for ax in (ax_t, ax_f):
        ax.grid(True, lw=0.3)
        ax.legend(loc="best", fontsize="x-small")
    fig.suptitle(f"{rec.name}: residual measured - simulated of {ch}")
    path = outdir / f"{rec.name}_impulse_residual.png"
    save_figure(fig, path, dpi=110)
    written.append(path)
    return written

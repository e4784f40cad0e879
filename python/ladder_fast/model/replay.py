"""The domain half of `simulate`: a recording's logged poses (or one pose held still) through the
model, statically or dynamically, with the contact events, and the residual against the readings
as the sensors see the model."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..io.io_safe import atomic_write
from ..io.recording import Recording, SensorSettings
from ..io.sensors import noise_by_channel, residuals, rms_by_channel
from ..names import CORNERS, SENSOR_CHANNELS
from . import sim

__all__ = [
    "Replay",
    "default_mode",
    "events_from_contact",
    "normalise_events",
    "plot_replay",
    "pose_history",
    "replay",
    "residual_table",
    "write_outputs_csv",
]


@dataclass
class Replay:
    """Model outputs y (n, 16) at times t (n,) and the lift-offs / touch-downs ({t, outrigger,
    kind}; on a static path the first row showing the new contact state)."""

    t: np.ndarray
    y: np.ndarray
    events: list[dict[str, Any]]


def default_mode(rec: Recording | None) -> str:
    """Dynamic for impulse recordings; static for sweeps, lift-off ramps (quasi-static), poses."""
    return "dynamic" if rec is not None and rec.test == "impulse" else "static"


def pose_history(
    rec: Recording | None,
    pose: tuple[float, float, float, float] | None,
    mode: str,
    duration: float,
    dt: float,
) -> tuple[np.ndarray, np.ndarray]:
    """(t, poses (n, 5)): the recording's, or the one pose at t = 0 (static) or held over
    0 .. duration at step dt (dynamic)."""
    if rec is not None:
        return rec.t, np.asarray(sim.poses_from_recording(rec), dtype=np.float64)
    assert pose is not None
    if mode == "static":
        return np.zeros(1), np.array([[*pose, 0.0]])
    t = np.arange(0.0, duration + 0.5 * dt, dt)
    return t, np.tile([*pose, 0.0], (len(t), 1))


def replay(vehicle: sim.Vehicle, t: np.ndarray, poses: np.ndarray, mode: str, p: Any) -> Replay:
    """The model along (t, poses): static equilibria per row, or the dynamic run sampled at t."""
    if mode == "static":
        result = sim.simulate_static(vehicle, poses, p=p)
        y = np.asarray(result.y, dtype=np.float64)
        return Replay(t, y, events_from_contact(t, result.contact))
    run = sim.simulate_dynamic(vehicle, t, poses, t_out=t, p=p)
    t_res = np.asarray(run.t, dtype=np.float64)
    y = np.asarray(run.y, dtype=np.float64)
    if len(t_res) != len(t) or not np.allclose(t_res, t, rtol=0, atol=1e-9):
        y = np.column_stack([np.interp(t, t_res, y[:, i]) for i in range(y.shape[1])])
    return Replay(t, y, normalise_events(run.events))


def residual_table(
    rec: Recording, y: np.ndarray, vehicle: sim.Vehicle, where: str
) -> tuple[SensorSettings, dict[str, float | None], dict[str, float]]:
    """(the recording's sensors with the vehicle's noise, RMS residual per channel over the cells
    holding a reading, the noise level per channel)."""
    sensors = rec.sensors.with_vehicle_noise(vehicle.sensors, where=where)
    return sensors, rms_by_channel(residuals(rec, y, sensors)), noise_by_channel(sensors)


def events_from_contact(t: np.ndarray, contact: np.ndarray) -> list[dict[str, Any]]:
    """Lift-offs and touch-downs of a static path: the first row showing the new contact state."""
    c = np.asarray(contact, dtype=bool)
    events = []
    for r in np.flatnonzero(np.any(c[1:] != c[:-1], axis=1)) + 1:
        for m in np.flatnonzero(c[r] != c[r - 1]):
            kind = "touchdown" if c[r, m] else "liftoff"
            events.append({"t": float(t[r]), "outrigger": CORNERS[m], "kind": kind})
    return events


def normalise_events(events: Iterable[Any]) -> list[dict[str, Any]]:
    """Events as {t, outrigger name, kind}, from dicts or (t, outrigger, kind) tuples."""
    out = []
    for ev in events or []:
        if not isinstance(ev, dict):
            ev = {"t": ev[0], "outrigger": ev[1], "kind": ev[2]}
        who = ev["outrigger"]
        if isinstance(who, int | np.integer):
            who = CORNERS[int(who)]
        out.append({"t": float(ev["t"]), "outrigger": str(who), "kind": str(ev["kind"])})
    return out


def write_outputs_csv(path: Path, t: np.ndarray, y: np.ndarray, label: str = "") -> None:
    """t and the 16 model outputs, one row per time (forces to 1 mN, angles to 10 significant),
    written atomically (`label`: the option that named the file, for messages)."""
    fmt = ",".join(["%.6f"] + ["%.3f"] * 8 + ["%.9e"] * 8)
    lines = [",".join(("t",) + SENSOR_CHANNELS)]
    lines += [fmt % tuple(row) for row in np.column_stack([t, y]).tolist()]
    atomic_write(path, "\n".join(lines) + "\n", label)


def plot_replay(
    outdir: str | Path,
    name: str,
    mode: str,
    t: np.ndarray,
    y: np.ndarray,
    rec: Recording | None = None,
    sensors: SensorSettings | None = None,
) -> list[Path]:
    """NAME_*.png per channel group: with a recording, measured vs simulated as the sensors see
    the model (`sensors`: the settings `residual_table` used, for the noise band) against the
    recording's own x axis; without one, the model outputs against time."""
    from ..io.sensors import noise_levels, sensor_view
    from ..plots.channels import plot_channels, recording_x_axis

    if rec is None:
        return plot_channels(outdir, name, t, "t (s)", y, None, title=f"{name} ({mode})")
    x, x_label = recording_x_axis(rec)
    return plot_channels(
        outdir,
        name,
        x,
        x_label,
        sensor_view(y, rec.sensors),
        rec.y,
        sigma=noise_levels(sensors if sensors is not None else rec.sensors),
        title=f"{name} ({mode}; measured vs simulated as the sensors see it)",
    )

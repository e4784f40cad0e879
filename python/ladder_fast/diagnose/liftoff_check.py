"""The critical moment of a lift-off ramp (paper sec. 4, eq. 49), measured and simulated by the
nominal and the extended model, so that a diagnosis shows what its finding does to it."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from ..model import sim
from ..names import CORNERS
from .data import RecordingData

if TYPE_CHECKING:
    from .engine import Diagnosis
    from .refit import ExtendedModel

__all__ = ["critical_moments", "lifting_outrigger", "measured_critical_moment"]


def _mabs(vehicle: sim.Vehicle, poses: np.ndarray) -> np.ndarray:
    u = sim.pose_loads(vehicle, poses[:, :4])
    m_abs: np.ndarray = np.hypot(u[:, 1], u[:, 2])
    return m_abs


def lifting_outrigger(data: RecordingData) -> int | None:
    """The outrigger whose scale goes from loaded to the plate weight during the ramp."""
    floor = data.plate + 1.5 * data.rec.sensors.scale_resolution
    best = None
    for m in range(4):
        have = data.mask[:, m]
        v = data.meas[have, m]
        if len(v) < 6:
            continue
        if v[0] > floor and np.all(v[-3:] <= floor):
            drop = v[0] - v[-1]
            if best is None or drop > best[1]:
                best = (m, drop)
    return None if best is None else best[0]


def measured_critical_moment(vehicle: sim.Vehicle, data: RecordingData, m: int) -> float:
    """Mabs (N m) where the readings of outrigger m, extrapolated linearly in Mabs over its last
    loaded samples, reach zero force (the plate weight)."""
    have = data.mask[:, m]
    v = data.meas[have, m] - data.plate
    mab = _mabs(vehicle, data.poses[have])
    loaded = v > 1.5 * data.rec.sensors.scale_resolution
    idx = np.flatnonzero(loaded)
    if len(idx) < 3:
        return float("nan")
    last = idx[-min(12, len(idx)) :]
    a, b = np.polyfit(mab[last], v[last], 1)
    return float(-b / a) if a != 0 else float("nan")


def simulated_critical_moment(
    vehicle: sim.Vehicle, data: RecordingData, m: int, y: np.ndarray
) -> float:
    """Mabs where the model's force of outrigger m (y (n, >=16) at the rows) first reaches 0,
    interpolated between the rows by the slope before it."""
    f = y[:, m]
    mab = _mabs(vehicle, data.poses)
    zero = np.flatnonzero(f <= 0.0)
    if len(zero) == 0 or zero[0] < 2:
        return float("nan")
    k = zero[0] - 1  # last loaded row
    slope = (f[k] - f[k - 1]) / max(mab[k] - mab[k - 1], 1e-12)
    if slope >= 0:
        return float(mab[k])
    return float(mab[k] - f[k] / slope)


def critical_moments(
    diag: Diagnosis,
    model_before: ExtendedModel,
    z_before: np.ndarray,
    model_after: ExtendedModel,
    z_after: np.ndarray,
) -> list[dict[str, Any]]:
    """For each lift-off recording of the diagnosis: the outrigger that lifts, M_crit measured,
    simulated by the nominal fit and by the extended model, and the relative errors (eq. 49)."""
    rows = []
    veh = model_before.ctx.vehicle
    for i, data in enumerate(model_before.ctx.datas):
        if data.test != "liftoff":
            continue
        m = lifting_outrigger(data)
        if m is None:
            continue
        meas = measured_critical_moment(veh, data, m)
        out = {"recording": data.name, "outrigger": CORNERS[m], "M_crit_meas": meas}
        for tag, model, z in (("before", model_before, z_before), ("after", model_after, z_after)):
            p, eff = model.unpack(z)
            y = model.plants[i].outputs(p, eff)
            msim = simulated_critical_moment(veh, data, m, y)
            out[f"M_crit_{tag}"] = msim
            out[f"err_rel_{tag}"] = (msim - meas) / meas if meas else float("nan")
        rows.append(out)
    return rows

"""The readings of a recording as the diagnosis sees them: cells, noise level, poses, test parts."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..io.recording import Recording
from ..io.sensors import DEFAULT_STRAIN_NOISE, STRAIN_RESOLUTION, noise_level, noise_levels
from ..names import SENSOR_CHANNELS, STRAIN_COLUMN

__all__ = ["CHANNELS", "N_CH", "STRAIN", "RecordingData", "channel_groups"]

#: The channels the diagnosis compares: the 16 model outputs, then the ladder strain gauge.
CHANNELS: tuple[str, ...] = tuple(SENSOR_CHANNELS) + (STRAIN_COLUMN,)
N_CH = len(CHANNELS)
STRAIN = N_CH - 1
_N_OUT = 4
_N_SCALE = 8


def channel_groups() -> dict[str, tuple[str, ...]]:
    """Named groups of channels a sensor effect may act on together (one lag for many channels:
    the same logger filter or sensor type)."""
    return {
        "inclinometers": tuple(SENSOR_CHANNELS[8:16]),
        "scales": tuple(SENSOR_CHANNELS[:8]),
        "outrigger scales": tuple(SENSOR_CHANNELS[:4]),
        "tyre scales": tuple(SENSOR_CHANNELS[4:8]),
        "phi": tuple(SENSOR_CHANNELS[8:12]),
        "psi": tuple(SENSOR_CHANNELS[12:16]),
        # one inclinometer per chassis body reads both its angles
        **{f"inclinometer B{i}": (f"phi{i}", f"psi{i}") for i in range(1, 5)},
    }


@dataclass
class RecordingData:
    """One recording prepared for the diagnosis.

    meas (n, 17) readings (NaN = no value) in CHANNELS order; mask (n, 17) the cells that hold a
    reading; sigma (17,) the noise level of a reading about the model, from the sensor model
    (sqrt(noise^2 + resolution^2 / 12)); poses (n, 5) theta, alpha, L, payload, alpha_rate_cmd;
    quasi_static: the test is slow enough for the static path (sweep, lift-off ramp);
    direction (n,) the turn direction of a sweep (+1 / -1, 0 otherwise); uniq / inverse: the
    distinct static poses in path order and the row -> pose map (a static model without
    hysteresis gives the same outputs at the same pose, so a sweep there and back is solved
    once).
    """

    rec: Recording
    meas: np.ndarray
    mask: np.ndarray
    sigma: np.ndarray
    poses: np.ndarray
    quasi_static: bool
    direction: np.ndarray
    uniq: np.ndarray
    inverse: np.ndarray
    plate: float

    @property
    def name(self) -> str:
        return self.rec.name

    @property
    def test(self) -> str:
        return self.rec.test

    @property
    def t(self) -> np.ndarray:
        return self.rec.t

    @property
    def cells(self) -> np.ndarray:
        """Flat indices (channel-major: channel * n + row) of the cells holding a reading."""
        c: np.ndarray | None = getattr(self, "_cells", None)
        if c is None:
            c = np.flatnonzero(self.mask.T.reshape(-1))
            self._cells: np.ndarray | None = c
        return c

    def mask_changed(self) -> None:
        """Drop the cached `cells` after the mask was changed in place."""
        self._cells = None

    @property
    def n_cells(self) -> int:
        return int(self.mask.sum())

    @property
    def channels_with_data(self) -> list[int]:
        return [int(i) for i in np.flatnonzero(self.mask.any(axis=0))]

    @classmethod
    def build(cls, rec: Recording, vehicle_sensors: dict[str, Any]) -> RecordingData:
        sensors = rec.sensors.with_vehicle_noise(vehicle_sensors)
        sigma = np.empty(N_CH)
        sigma[:16] = noise_levels(sensors)
        sigma[STRAIN] = noise_level(sensors.strain_noise or DEFAULT_STRAIN_NOISE, STRAIN_RESOLUTION)
        meas = np.column_stack([rec.y, rec.ladder_strain]).astype(np.float64)
        mask = ~np.isnan(meas)
        poses = np.column_stack(
            [rec.theta, rec.alpha, rec.L, rec.payload, rec.alpha_rate_cmd]
        ).astype(np.float64)
        quasi_static = rec.test in ("sweep", "liftoff")
        direction = np.zeros(len(rec), dtype=int)
        if rec.test == "sweep":
            from ..io.preprocess import PreprocessError, sweep_directions

            try:
                direction = sweep_directions(rec)
            except PreprocessError:
                direction = np.zeros(len(rec), dtype=int)
        # distinct static poses in the order the path first reaches them
        key = np.round(poses[:, :4], 9)
        _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
        order = np.argsort(first)
        rank = np.empty_like(order)
        rank[order] = np.arange(len(order))
        uniq = first[order]
        inverse = rank[np.asarray(inverse).ravel()]
        return cls(
            rec=rec,
            meas=meas,
            mask=mask,
            sigma=sigma,
            poses=poses,
            quasi_static=quasi_static,
            direction=direction,
            uniq=uniq,
            inverse=inverse,
            plate=float(rec.sensors.plate_weight),
        )

    def x_axis(self) -> tuple[np.ndarray, str, str]:
        """What the test is best read against: (values, label, unit)."""
        if self.test == "sweep":
            return np.degrees(self.rec.theta), "swing angle theta", "deg"
        if self.test == "liftoff":
            return np.asarray(self.rec.L), "ladder length L", "m"
        return np.asarray(self.rec.t), "time t", "s"

    def describe(self) -> str:
        n = len(self.rec)
        dur = float(self.t[-1] - self.t[0])
        extra = ""
        if self.test == "sweep":
            lo, hi = math.degrees(self.poses[:, 0].min()), math.degrees(self.poses[:, 0].max())
            extra = f", theta {lo:.0f}..{hi:.0f} deg"
        elif self.test == "liftoff":
            extra = f", L {self.poses[:, 2].min():.1f}..{self.poses[:, 2].max():.1f} m"
        return f"{self.name} ({self.test}, {n} rows, {dur:.0f} s{extra})"

"""Maneuvers as data: elevation and slew command histories built from a vehicle's [ladder] limits.

A maneuver is the elevation drive's command alpha_rate_cmd(t) of MODEL.md sec. 7 (each value
holding from its own time until the next) and the slew drive's command (a rate reached with the
drive's ramp, docs/LADDER_MODES.md), starting at rest at the ladder's pose. The chassis sees an
elevation command through the drive (tau_e alphaddot + alphadot = cmd) and the ladder's first
vertical bending mode (the load of sec. 7, `ladder_mode.simulate_ladder_mode`, one-way), a slew
command through theta(t), the first horizontal bending mode and the slewing inertia loads
(`slewing.simulate_maneuver`, one-way).

Named maneuvers (`MANEUVERS`); the elevation ones raise the ladder (positive rate, as the
impulse test), the slew ones turn it clockwise (seen from above) from the pose's swing angle:
- `elevation_start_stop`: the drive at its maximum rate `elevation_rate_max_deg` for a pulse of
  0.5 s, then stopped: the impulse test's excitation (MODEL.md sec. 9).
- `elevation_emergency_stop`: the drive at full rate for 3 s (up to speed: 8.6 tau_e of alpha),
  then the command dropped to zero at once: the fastest stop the drive model allows (the drive
  decelerates with its own time constant `elevation_time_constant`).
- `slew_start_stop`: the slew drive started from rest towards `slew_rate_max_deg`, reached
  after its ramp `slew_ramp_time`, then stopped with the same ramp.
- `slew_emergency_stop`: the slew drive up to its maximum rate (its ramp) and 1 s at that
  rate, then stopped with the emergency ramp `slew_emergency_ramp_time`.
- a user's own maneuver: a CSV table with the header `t,elevation_rate`, `t,slew_rate` or
  `t,elevation_rate,slew_rate` (s, deg/s), one command per row, t strictly increasing
  (`read_maneuver_table`); a slew rate is reached with the drive's ramp.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from ..model.sim import Vehicle

from ..errors import InputError
from ..io.io_safe import clip

__all__ = [
    "MANEUVERS",
    "MAX_TABLE_BYTES",
    "MAX_TABLE_ROWS",
    "MAX_DURATION_S",
    "Maneuver",
    "ManeuverError",
    "elevation_emergency_stop",
    "elevation_start_stop",
    "get_maneuver",
    "read_maneuver_table",
    "slew_emergency_stop",
    "slew_start_stop",
]

#: Bounds of a user's table, checked before it is parsed (a command table is small).
MAX_TABLE_BYTES = 16 * 2**20
MAX_TABLE_ROWS = 100_000
#: Longest table (s): each run tabulates its load every 2 ms (ladder_mode.TABLE_DT), and a time
#: axis of the core holds at most 1,000,000 samples.
MAX_DURATION_S = 600.0
#: The columns of a maneuver table: t first, then one or both commands.
TABLE_COMMANDS = ("elevation_rate", "slew_rate")
TABLE_HEADERS = "'t,elevation_rate', 't,slew_rate' or 't,elevation_rate,slew_rate' (s, deg/s)"
#: Slack on the drive's maximum rate (deg/s): a table written with the rounded limit passes.
RATE_SLACK_DEG_S = 1e-6


class ManeuverError(InputError):
    """An unknown maneuver or a bad maneuver table; the message names file, row and column."""


@dataclass(frozen=True)
class Maneuver:
    """An elevation-rate command history: at times t (s, from t[0], when the drive starts at
    rest) the command rate (rad/s) holds until the next time; and optionally a slew command:
    from slew_t[i] the slew drive runs towards slew_rate[i] (rad/s) with the acceleration
    slew_accel[i] (rad/s^2, its ramp). `name`, `description` and `source` (the table's path, or
    None for a named one) say what it is."""

    name: str
    description: str
    t: np.ndarray
    rate: np.ndarray
    source: str | None = None
    slew_t: np.ndarray | None = None
    slew_rate: np.ndarray | None = None
    slew_accel: np.ndarray | None = None

    @property
    def slews(self) -> bool:
        """True when the maneuver turns the ladder (a slew command that is not all zero)."""
        return self.slew_rate is not None and bool(np.any(self.slew_rate != 0.0))

    @property
    def t_last_change(self) -> float:
        """Time (s) of the last command row: after it the command holds its last value."""
        if self.slews:
            assert self.slew_t is not None
            return max(float(self.t[-1]), float(self.slew_t[-1]))
        return float(self.t[-1])

    def settle_time(self, tau_e: float, mode_period: float) -> float:
        """End (s) of the run that sees every extreme of the response: the drives settled after
        their last command (the elevation to e^-5 in 5 tau_e, the slew drive at its target after
        at most (largest rate + last target) / its ramp's acceleration), then two periods of the
        slowest ladder mode (`mode_period`); after that its free oscillation only decays (the
        chassis modes ring faster and die sooner)."""
        end = float(self.t[-1]) + 5.0 * tau_e
        if self.slews:
            assert self.slew_t is not None and self.slew_rate is not None
            assert self.slew_accel is not None
            reach = (np.abs(self.slew_rate).max() + abs(float(self.slew_rate[-1]))) / float(
                self.slew_accel[-1]
            )
            end = max(end, float(self.slew_t[-1]) + float(reach))
        return end + 2.0 * mode_period

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "name": self.name,
            "description": self.description,
            "source": self.source,
            "t": [float(x) for x in self.t],
            "elevation_rate_deg_s": [math.degrees(float(x)) for x in self.rate],
            "holds": "each rate holds from its own time until the next row; the drive starts at "
            "rest at the first time and the last rate holds to the end of the run",
        }
        if self.slew_t is not None and self.slew_rate is not None and self.slew_accel is not None:
            out.update(
                {
                    "slew_t": [float(x) for x in self.slew_t],
                    "slew_rate_deg_s": [math.degrees(float(x)) for x in self.slew_rate],
                    "slew_accel_deg_s2": [math.degrees(float(x)) for x in self.slew_accel],
                    "slew_holds": "from each slew_t the slew drive runs towards its rate with "
                    "its acceleration (the ramp) and holds it; clockwise seen from above is "
                    "positive; it starts at rest at the pose's swing angle",
                }
            )
        return out


def _rate_max(vehicle: Vehicle) -> float:
    return float(vehicle.ladder["elevation_rate_max"])


def elevation_start_stop(vehicle: Vehicle, pulse: float = 0.5) -> Maneuver:
    """The elevation drive at its maximum rate for `pulse` s from rest, then stopped (the impulse
    test of MODEL.md sec. 9)."""
    rm = _rate_max(vehicle)
    return Maneuver(
        "elevation_start_stop",
        f"elevation drive at its maximum rate {math.degrees(rm):g} deg/s ([ladder] "
        f"elevation_rate_max_deg) for {pulse:g} s from rest, then stopped (the impulse test)",
        np.array([0.0, pulse]),
        np.array([rm, 0.0]),
    )


def elevation_emergency_stop(vehicle: Vehicle, run: float = 3.0) -> Maneuver:
    """The elevation drive at full rate for `run` s (up to speed), then its command dropped to zero
    at once (the drive decelerates with its time constant)."""
    rm = _rate_max(vehicle)
    tau = float(vehicle.ladder["elevation_time_constant"])
    return Maneuver(
        "elevation_emergency_stop",
        f"elevation drive at full rate {math.degrees(rm):g} deg/s for {run:g} s "
        f"({run / tau:.1f} drive time constants: up to speed), then the command dropped to zero "
        f"at once (the drive stops with its time constant {tau:g} s)",
        np.array([0.0, run]),
        np.array([rm, 0.0]),
    )


def _slew(vehicle: Vehicle) -> tuple[float, float, float]:
    lad = vehicle.ladder
    rm = float(lad["slew_rate_max"])
    return rm, rm / float(lad["slew_ramp_time"]), rm / float(lad["slew_emergency_ramp_time"])


_AT_REST = (np.array([0.0]), np.array([0.0]))


def slew_start_stop(vehicle: Vehicle) -> Maneuver:
    """The slew drive started from rest towards its maximum rate, reached after its ramp, then
    stopped with the same ramp (clockwise from the pose's swing angle)."""
    rm, a, _ = _slew(vehicle)
    ramp = rm / a
    return Maneuver(
        "slew_start_stop",
        f"slew drive from rest to its maximum rate {math.degrees(rm):g} deg/s ([ladder] "
        f"slew_rate_max_deg) with its ramp of {ramp:g} s (slew_ramp_time), then stopped with the "
        f"same ramp: {math.degrees(rm * ramp):g} deg clockwise from the swing angle",
        *_AT_REST,
        slew_t=np.array([0.0, ramp]),
        slew_rate=np.array([rm, 0.0]),
        slew_accel=np.array([a, a]),
    )


def slew_emergency_stop(vehicle: Vehicle, hold: float = 1.0) -> Maneuver:
    """The slew drive up to its maximum rate (its ramp), `hold` s at that rate, then stopped with
    the emergency ramp (clockwise from the pose's swing angle)."""
    rm, a, ae = _slew(vehicle)
    run = rm / a + hold
    return Maneuver(
        "slew_emergency_stop",
        f"slew drive up to its maximum rate {math.degrees(rm):g} deg/s with its ramp of "
        f"{rm / a:g} s, {hold:g} s at that rate, then an emergency stop with the ramp of "
        f"{rm / ae:g} s ([ladder] slew_emergency_ramp_time); clockwise from the swing angle",
        *_AT_REST,
        slew_t=np.array([0.0, run]),
        slew_rate=np.array([rm, 0.0]),
        slew_accel=np.array([a, ae]),
    )


#: The named maneuvers: name -> builder(vehicle).
MANEUVERS = {
    "elevation_start_stop": elevation_start_stop,
    "elevation_emergency_stop": elevation_emergency_stop,
    "slew_start_stop": slew_start_stop,
    "slew_emergency_stop": slew_emergency_stop,
}


def read_maneuver_table(path: str | Path, vehicle: Vehicle) -> Maneuver:
    """A maneuver from a CSV table with the header `t,elevation_rate`, `t,slew_rate` or
    `t,elevation_rate,slew_rate` (s, deg/s): a header row, then one command per row, t finite,
    >= 0 and strictly increasing, |elevation_rate| at most the vehicle's elevation_rate_max_deg,
    |slew_rate| at most its slew_rate_max_deg (reached with the drive's ramp). Anything else is a
    ManeuverError naming the file, row (the line of the file, the header is row 1) and column."""
    p = Path(path)
    where = str(p)
    try:
        size = p.stat().st_size
    except OSError as exc:
        raise ManeuverError(f"{where}: cannot read the maneuver table ({exc.strerror})") from None
    if not p.is_file():
        raise ManeuverError(f"{where}: not a file (a maneuver table is a CSV file)")
    if size > MAX_TABLE_BYTES:
        raise ManeuverError(
            f"{where}: {size} bytes; a maneuver table is at most {MAX_TABLE_BYTES // 2**20} MiB"
        )
    try:
        text = p.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise ManeuverError(
            f"{where}: cannot read the maneuver table as UTF-8 text ({exc})"
        ) from None
    rows = list(csv.reader(text.splitlines()))
    if not rows or not any(c.strip() for c in rows[0]):
        raise ManeuverError(f"{where}: empty; expected a header row {TABLE_HEADERS}")
    header = [c.strip() for c in rows[0]]
    commands = header[1:]
    known = ("t", *TABLE_COMMANDS)
    extra = [c for c in header if c not in known]
    dupes = [c for c in header if header.count(c) > 1]
    if extra or dupes or not header or header[0] != "t" or not commands:
        why = (
            f"unknown column {clip(extra[0], 40)!r}"
            if extra
            else f"column {dupes[0]!r} twice"
            if dupes
            else "missing column 'elevation_rate' (or 'slew_rate')"
            if not commands
            else "columns out of order (t first)"
        )
        raise ManeuverError(f"{where}: row 1: {why}; the header must be {TABLE_HEADERS}")
    body = [(i + 1, r) for i, r in enumerate(rows) if i > 0 and any(c.strip() for c in r)]
    if not body:
        raise ManeuverError(f"{where}: no command rows below the header")
    if len(body) > MAX_TABLE_ROWS:
        raise ManeuverError(f"{where}: {len(body)} rows; at most {MAX_TABLE_ROWS}")
    lad = vehicle.ladder
    limits = {
        "elevation_rate": (math.degrees(_rate_max(vehicle)), "elevation_rate_max_deg"),
        "slew_rate": (math.degrees(float(lad["slew_rate_max"])), "slew_rate_max_deg"),
    }
    values = np.empty((len(body), len(header)))
    for k, (line, r) in enumerate(body):
        if len(r) != len(header):
            raise ManeuverError(
                f"{where}: row {line}: {len(r)} cells, expected {len(header)} ({', '.join(header)})"
            )
        for c, (col, cell) in enumerate(zip(header, r, strict=True)):
            try:
                value = float(cell)
            except ValueError:
                raise ManeuverError(
                    f"{where}: row {line}, column '{col}': {clip(cell.strip(), 40)!r} is not a "
                    "number"
                ) from None
            if not math.isfinite(value):
                raise ManeuverError(f"{where}: row {line}, column '{col}': {value} is not finite")
            if col in limits and abs(value) > limits[col][0] + RATE_SLACK_DEG_S:
                lim, key = limits[col]
                raise ManeuverError(
                    f"{where}: row {line}, column '{col}': {value:g} deg/s beyond the drive's "
                    f"maximum {lim:g} deg/s (vehicle {vehicle.name} [ladder] {key})"
                )
            values[k, c] = value
        t_k = values[k, 0]
        if t_k < 0:
            raise ManeuverError(f"{where}: row {line}, column 't': {t_k:g} s is before 0")
        if k and not t_k > values[k - 1, 0]:
            raise ManeuverError(
                f"{where}: row {line}, column 't': {t_k:g} s does not follow "
                f"{values[k - 1, 0]:g} s (t must increase strictly)"
            )
    t = values[:, 0]
    if t[-1] - t[0] > MAX_DURATION_S:
        raise ManeuverError(
            f"{where}: row {body[-1][0]}, column 't': the table spans {t[-1] - t[0]:g} s; at most "
            f"{MAX_DURATION_S:g} s"
        )
    t = t - t[0]
    cols = {c: np.radians(values[:, i]) for i, c in enumerate(header) if i}
    what = " and ".join(c.replace("_", "-") for c in commands)
    slew: dict[str, Any] = {}
    if "slew_rate" in cols:
        _, a, _ = _slew(vehicle)
        slew = {"slew_t": t, "slew_rate": cols["slew_rate"], "slew_accel": np.full(len(t), a)}
    elev_t, elev_rate = (t, cols["elevation_rate"]) if "elevation_rate" in cols else _AT_REST
    return Maneuver(
        p.stem,
        f"user table {p.name}: {len(body)} {what} commands over {t[-1]:g} s",
        elev_t,
        elev_rate,
        source=where,
        **slew,
    )


def get_maneuver(name: str, vehicle: Vehicle) -> Maneuver:
    """A named maneuver of `MANEUVERS` built for the vehicle, or a table file (a path ending in
    .csv, or an existing file); else a ManeuverError listing the names."""
    if name in MANEUVERS:
        return MANEUVERS[name](vehicle)
    if name.lower().endswith(".csv") or Path(name).is_file():
        return read_maneuver_table(name, vehicle)
    raise ManeuverError(
        f"--maneuver {clip(name, 60)!r}: unknown maneuver; expected one of "
        f"{', '.join(MANEUVERS)} or a CSV table with the header {TABLE_HEADERS}"
    )

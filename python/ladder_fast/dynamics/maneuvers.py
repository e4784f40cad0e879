"""Maneuvers as data: elevation-rate command histories built from a vehicle's [ladder] limits.

A maneuver is the elevation drive's command alpha_rate_cmd(t) of MODEL.md sec. 7 (each value
holding from its own time until the next), starting at rest at the ladder's pose. The chassis
sees it through the drive (tau_e alphaddot + alphadot = cmd) and the ladder's first vertical
bending mode: the load of sec. 7 (`ladder_mode.simulate_ladder_mode`, one-way).

Named maneuvers (`MANEUVERS`), all raising the ladder (positive rate, as the impulse test):
- `elevation_start_stop`: the drive at its maximum rate `elevation_rate_max_deg` for a pulse of
  0.5 s, then stopped: the impulse test's excitation (MODEL.md sec. 9).
- `elevation_emergency_stop`: the drive at full rate for 3 s (up to speed: 8.6 tau_e of alpha),
  then the command dropped to zero at once: the fastest stop the drive model allows (the drive
  decelerates with its own time constant `elevation_time_constant`).
- a user's own maneuver: a CSV table with the header `t,elevation_rate` (s, deg/s), one command
  per row, t strictly increasing (`read_maneuver_table`).

Not here (yet): slewing maneuvers. A slew excites the ladder set sideways, through its first
horizontal bending mode, which the model does not contain (issue 14 item 1); without it a
slewing limit would be the static one and misleading.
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
]

#: Bounds of a user's table, checked before it is parsed (a command table is small).
MAX_TABLE_BYTES = 16 * 2**20
MAX_TABLE_ROWS = 100_000
#: Longest table (s): each run tabulates its load every 2 ms (ladder_mode.TABLE_DT), and a time
#: axis of the core holds at most 1,000,000 samples.
MAX_DURATION_S = 600.0
#: The columns of a maneuver table, in this order.
TABLE_COLUMNS = ("t", "elevation_rate")
#: Slack on the drive's maximum rate (deg/s): a table written with the rounded limit passes.
RATE_SLACK_DEG_S = 1e-6


class ManeuverError(InputError):
    """An unknown maneuver or a bad maneuver table; the message names file, row and column."""


@dataclass(frozen=True)
class Maneuver:
    """An elevation-rate command history: at times t (s, from t[0], when the drive starts at
    rest) the command rate (rad/s) holds until the next time. `name`, `description` and
    `source` (the table's path, or None for a named one) say what it is."""

    name: str
    description: str
    t: np.ndarray
    rate: np.ndarray
    source: str | None = None

    @property
    def t_last_change(self) -> float:
        """Time (s) of the last command row: after it the command holds its last value."""
        return float(self.t[-1])

    def settle_time(self, tau_e: float, mode_period: float) -> float:
        """End (s) of the run that sees every extreme of the response: the drive settled to
        e^-5 after the last command (5 tau_e), then two periods of the ladder mode; after that
        its free oscillation only decays (the chassis modes ring faster and die sooner)."""
        return self.t_last_change + 5.0 * tau_e + 2.0 * mode_period

    def to_json(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "description": self.description,
            "source": self.source,
            "t": [float(x) for x in self.t],
            "elevation_rate_deg_s": [math.degrees(float(x)) for x in self.rate],
            "holds": "each rate holds from its own time until the next row; the drive starts at "
            "rest at the first time and the last rate holds to the end of the run",
        }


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


#: The named maneuvers: name -> builder(vehicle).
MANEUVERS = {
    "elevation_start_stop": elevation_start_stop,
    "elevation_emergency_stop": elevation_emergency_stop,
}


def read_maneuver_table(path: str | Path, vehicle: Vehicle) -> Maneuver:
    """A maneuver from a CSV table `t,elevation_rate` (s, deg/s): a header row, then one command
    per row, t finite, >= 0 and strictly increasing, |rate| at most the vehicle's
    elevation_rate_max_deg. Anything else is a ManeuverError naming the file, row (the line of
    the file, the header is row 1) and column."""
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
        raise ManeuverError(f"{where}: empty; expected a header row 't,elevation_rate'")
    header = [c.strip() for c in rows[0]]
    if tuple(header) != TABLE_COLUMNS:
        extra = [c for c in header if c not in TABLE_COLUMNS]
        missing = [c for c in TABLE_COLUMNS if c not in header]
        why = (
            f"unknown column {clip(extra[0], 40)!r}"
            if extra
            else f"missing column {missing[0]!r}"
            if missing
            else "columns out of order"
        )
        raise ManeuverError(
            f"{where}: row 1: {why}; the header must be 't,elevation_rate' (s, deg/s)"
        )
    body = [(i + 1, r) for i, r in enumerate(rows) if i > 0 and any(c.strip() for c in r)]
    if not body:
        raise ManeuverError(f"{where}: no command rows below the header")
    if len(body) > MAX_TABLE_ROWS:
        raise ManeuverError(f"{where}: {len(body)} rows; at most {MAX_TABLE_ROWS}")
    rm_deg = math.degrees(_rate_max(vehicle))
    t = np.empty(len(body))
    rate = np.empty(len(body))
    for k, (line, r) in enumerate(body):
        if len(r) != 2:
            raise ManeuverError(
                f"{where}: row {line}: {len(r)} cells, expected 2 (t, elevation_rate)"
            )
        for col, cell, out in (("t", r[0], t), ("elevation_rate", r[1], rate)):
            try:
                value = float(cell)
            except ValueError:
                raise ManeuverError(
                    f"{where}: row {line}, column '{col}': {clip(cell.strip(), 40)!r} is not a "
                    "number"
                ) from None
            if not math.isfinite(value):
                raise ManeuverError(f"{where}: row {line}, column '{col}': {value} is not finite")
            out[k] = value
        if t[k] < 0:
            raise ManeuverError(f"{where}: row {line}, column 't': {t[k]:g} s is before 0")
        if k and not t[k] > t[k - 1]:
            raise ManeuverError(
                f"{where}: row {line}, column 't': {t[k]:g} s does not follow {t[k - 1]:g} s "
                "(t must increase strictly)"
            )
        if abs(rate[k]) > rm_deg + RATE_SLACK_DEG_S:
            raise ManeuverError(
                f"{where}: row {line}, column 'elevation_rate': {rate[k]:g} deg/s beyond the "
                f"drive's maximum {rm_deg:g} deg/s (vehicle {vehicle.name} [ladder] "
                "elevation_rate_max_deg)"
            )
    if t[-1] - t[0] > MAX_DURATION_S:
        raise ManeuverError(
            f"{where}: row {body[-1][0]}, column 't': the table spans {t[-1] - t[0]:g} s; at most "
            f"{MAX_DURATION_S:g} s"
        )
    return Maneuver(
        p.stem,
        f"user table {p.name}: {len(body)} elevation-rate commands over {t[-1] - t[0]:g} s",
        t - t[0],
        np.radians(rate),
        source=where,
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
        f"{', '.join(MANEUVERS)} or a CSV table t,elevation_rate (s, deg/s)"
    )

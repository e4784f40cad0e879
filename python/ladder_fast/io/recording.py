"""Read, validate and write recordings (MODEL.md sec. 9): NAME.csv[.gz] plus NAME.json."""

from __future__ import annotations

import copy
import dataclasses
import gzip
import io
import json
import math
import os
import re
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import RecordingError
from ..names import (
    INCL_CHANNELS,
    SCALE_CHANNELS,
    SENSOR_CHANNELS,
    STRAIN_COLUMN,
)
from .io_safe import atomic_write, clip, read_json

__all__ = [
    "COLUMNS",
    "FORMAT",
    "G",
    "MAX_CSV_BYTES",
    "MAX_DURATION_S",
    "MAX_ROWS",
    "POSE_COLUMNS",
    "TEST_KINDS",
    "Recording",
    "RecordingError",
    "SensorSettings",
    "read_recording",
    "recording_paths",
    "write_recording",
]

G = 9.81  # m/s^2, exactly this value (MODEL.md)
FORMAT = "ladder-recording/1"
TEST_KINDS = ("sweep", "liftoff", "impulse")

POSE_COLUMNS = ("t", "theta", "alpha", "L", "payload", "alpha_rate_cmd")
#: Every CSV column, in the order the file must have them.
COLUMNS = POSE_COLUMNS + SENSOR_CHANNELS + (STRAIN_COLUMN,)
_COL_INDEX = {name: i for i, name in enumerate(COLUMNS)}
_SENSOR_SLICE = slice(len(POSE_COLUMNS), len(POSE_COLUMNS) + len(SENSOR_CHANNELS))

DEFAULT_UNITS = {
    "t": "s",
    "theta": "rad",
    "alpha": "rad",
    "L": "m",
    "payload": "kg",
    "alpha_rate_cmd": "rad/s",
    "FO_*": "N",
    "FW_*": "N",
    "phi*": "rad",
    "psi*": "rad",
    "ladder_strain": "um/m",
}

#: A recording needs at least this many data rows (one row has no history to replay).
MIN_ROWS = 2

# Size limits, checked before anything is parsed, so that a small .csv.gz that inflates to
# gigabytes (or a file of billions of rows) is refused in seconds instead of exhausting memory.
# A real recording is far below them: the bundled 6-minute sweep is 3601 rows, 0.5 MB.
#: Most bytes of CSV text (after gzip decompression) a recording may have: 512 MiB.
MAX_CSV_BYTES = 512 * 2**20
#: Most data rows a recording may have (a day at about 100 Hz).
MAX_ROWS = 10_000_000
#: Longest time span t[-1] - t[0] of a recording (s): one day.
MAX_DURATION_S = 86_400.0
#: Longest header line (bytes): 23 column names need about 200; checked while inflating, so a
#: file whose first line never ends is refused at once.
MAX_HEADER_BYTES = 65_536
# Longest echo of a file's cell or value in a message (characters).
_ECHO = 40
# Inflate in pieces of this size (bytes), checking the limits between pieces.
_INFLATE_PIECE = 4 * 2**20

# Plausibility limits that catch degrees where radians are required. A sweep runs theta over
# [0, 2 pi] (and a lift-off test may log -120 deg as -2.09 rad); elevation stays within
# +-90 deg; chassis angles are milliradians, so 0.2 rad (11 deg) is far beyond any real reading;
# the elevation drive does about 3 deg/s = 0.05 rad/s, so 1 rad/s means deg/s were logged.
THETA_LIMIT = 2.0 * math.pi + 0.1
ALPHA_LIMIT = 0.5 * math.pi
INCL_LIMIT = 0.2
ALPHA_RATE_LIMIT = 1.0

# Upper limits of the sensor settings (sidecar `sensors`, vehicle `[sensors]`), far beyond any
# real sensor; they keep the noise arithmetic (resolution^2 / 12) finite.
_SENSOR_LIMITS = {
    "period": 3600.0,  # s
    "resolution_kg": 1.0e4,  # kg
    "plate_weight": 1.0e5,  # N
    "resolution": INCL_LIMIT,  # rad
    "scale_period": 3600.0,
    "scale_resolution_kg": 1.0e4,
    "incl_period": 3600.0,
    "incl_resolution": INCL_LIMIT,
    "scale_noise": 1.0e5,  # N
    "incl_noise": INCL_LIMIT,  # rad
    "strain_noise": 1.0e6,  # um/m
}

# Number formats of the shared recordings, per column.
_FORMATS = (
    ("%.3f", "%.6f", "%.6f", "%.4f", "%.1f", "%.6f")
    + ("%.1f",) * len(SCALE_CHANNELS)
    + ("%.6e",) * len(INCL_CHANNELS)
    + ("%.2f",)
)

_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
_NAN_INF = {"nan", "inf", "infinity"}
# Any other byte sends the body to the slow, diagnosing parser.
_FAST_CHARS = b"0123456789eE+-.,\n"


@dataclass(frozen=True)
class SensorSettings:
    """Sampling of the sensors of a recording (sidecar `sensors`), plus optional noise levels.

    Periods in s; `scale_resolution_kg` in kg (the reading is a multiple of it times g);
    `plate_weight` in N; `incl_resolution` in rad. `incl_period` is the period at which the
    recording logs the inclinometers. The noise standard deviations (N, rad, um/m) are not part
    of a sidecar: they come from the vehicle file's `[sensors]` (see `with_vehicle_noise`).
    """

    scale_period: float
    scale_resolution_kg: float
    plate_weight: float
    incl_period: float
    incl_resolution: float
    scale_noise: float | None = None
    incl_noise: float | None = None
    strain_noise: float | None = None

    @property
    def scale_resolution(self) -> float:
        """Resolution of the wheel-load scales in N (`scale_resolution_kg` x g)."""
        return self.scale_resolution_kg * G

    @classmethod
    def from_sidecar(cls, sensors: Any, where: str = "sidecar") -> SensorSettings:
        """Read the sidecar's `sensors` object; a missing or bad value names its key."""
        if not isinstance(sensors, dict):
            raise RecordingError(f"{where}: key 'sensors' must be an object")
        values = {}
        for group, key, attr, allow_zero in (
            ("scales", "period", "scale_period", False),
            ("scales", "resolution_kg", "scale_resolution_kg", False),
            ("scales", "plate_weight", "plate_weight", True),
            ("inclinometers", "period", "incl_period", False),
            ("inclinometers", "resolution", "incl_resolution", False),
        ):
            dotted = f"sensors.{group}.{key}"
            block = sensors.get(group)
            if not isinstance(block, dict):
                raise RecordingError(f"{where}: key 'sensors.{group}' is missing or not an object")
            if key not in block:
                raise RecordingError(f"{where}: key '{dotted}' is missing")
            values[attr] = _positive(
                block[key], f"{where}: key '{dotted}'", allow_zero, _SENSOR_LIMITS[key]
            )
        return cls(**values)

    @classmethod
    def from_vehicle(
        cls,
        vehicle_sensors: dict[str, Any],
        incl_log_period: float | None = None,
        where: str = "vehicle",
    ) -> SensorSettings:
        """Settings from a vehicle file's `[sensors]` table (keys as in alpha.toml).

        `incl_log_period` is the recording's logging period of the inclinometers (default the
        vehicle's `incl_period`).
        """
        get = _getter(vehicle_sensors, where)
        return cls(
            scale_period=get("scale_period"),
            scale_resolution_kg=get("scale_resolution_kg"),
            plate_weight=get("plate_weight", allow_zero=True),
            incl_period=incl_log_period if incl_log_period is not None else get("incl_period"),
            incl_resolution=get("incl_resolution"),
            scale_noise=get("scale_noise", allow_zero=True),
            incl_noise=get("incl_noise", allow_zero=True),
            strain_noise=_optional(vehicle_sensors, "strain_noise", where),
        )

    def with_vehicle_noise(
        self, vehicle_sensors: dict[str, Any], where: str = "vehicle"
    ) -> SensorSettings:
        """These settings with the noise levels of a vehicle file's `[sensors]` table."""
        get = _getter(vehicle_sensors, where)
        return dataclasses.replace(
            self,
            scale_noise=get("scale_noise", allow_zero=True),
            incl_noise=get("incl_noise", allow_zero=True),
            strain_noise=_optional(vehicle_sensors, "strain_noise", where),
        )

    def to_sidecar(self, base: dict[str, Any] | None = None) -> dict[str, Any]:
        """The sidecar's `sensors` object (keeps other keys of `base`, e.g. the channel lists)."""
        out = copy.deepcopy(base) if isinstance(base, dict) else {}
        scales = out.setdefault("scales", {})
        scales["period"] = self.scale_period
        scales["resolution_kg"] = self.scale_resolution_kg
        scales["plate_weight"] = self.plate_weight
        scales.setdefault("channels", list(SCALE_CHANNELS))
        incl = out.setdefault("inclinometers", {})
        incl["period"] = self.incl_period
        incl["resolution"] = self.incl_resolution
        incl.setdefault("channels", list(INCL_CHANNELS))
        return out


def _echo(value: Any) -> str:
    """repr of a value from a file, cut to a readable length."""
    return clip(repr(value), _ECHO)


def _positive(value: Any, what: str, allow_zero: bool = False, upper: float = math.inf) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise RecordingError(f"{what} must be a number, got {_echo(value)}")
    try:
        v = float(value)
    except OverflowError:
        v = math.inf
    if not math.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise RecordingError(f"{what} must be finite and {bound}, got {_echo(value)}")
    if v > upper:
        raise RecordingError(f"{what} = {v:g} is beyond the plausible limit {upper:g}")
    return v


def _getter(table: Any, where: str) -> Callable[..., Any]:
    if not isinstance(table, dict):
        raise RecordingError(f"{where}: [sensors] must be a table")

    def get(key: str, allow_zero: bool = False) -> float:
        if key not in table:
            raise RecordingError(f"{where}: key 'sensors.{key}' is missing")
        return _positive(
            table[key], f"{where}: key 'sensors.{key}'", allow_zero, _SENSOR_LIMITS[key]
        )

    return get


def _optional(table: dict[str, Any], key: str, where: str) -> float | None:
    if key not in table:
        return None
    return _positive(
        table[key], f"{where}: key 'sensors.{key}'", allow_zero=True, upper=_SENSOR_LIMITS[key]
    )


@dataclass(eq=False)
class Recording:
    """One recording: the logged pose history and sensor readings (NaN where a cell is empty).

    `data` is (n, 23) float64 in the order of `COLUMNS`; the named properties (`t`, `theta`,
    `alpha`, `L`, `payload`, `alpha_rate_cmd`, `ladder_strain`, `y`, `pose`) are views of it.
    Units: s, rad, rad, m, kg, rad/s, N, rad, um/m. `path` is the CSV file it was read from
    (None if built in memory); `sidecar` is the parsed JSON sidecar.
    """

    name: str
    vehicle: str
    test: str
    sensors: SensorSettings
    data: np.ndarray
    sidecar: dict[str, Any] = field(default_factory=dict)
    path: Path | None = None

    def __post_init__(self) -> None:
        self.data = np.asarray(self.data, dtype=np.float64)
        if self.data.ndim != 2 or self.data.shape[1] != len(COLUMNS):
            raise ValueError(
                f"recording {self.name!r}: data must have shape (n, {len(COLUMNS)}), "
                f"got {self.data.shape}"
            )
        if self.test not in TEST_KINDS:
            raise ValueError(f"recording {self.name!r}: unknown test kind {self.test!r}")

    @classmethod
    def from_columns(
        cls,
        name: str,
        columns: dict[str, Any],
        sensors: SensorSettings,
        *,
        vehicle: str,
        test: str,
        notes: str = "",
    ) -> Recording:
        """Build a recording from arrays by column name; absent sensor columns are empty (NaN)."""
        unknown = sorted(set(columns) - set(COLUMNS))
        if unknown:
            raise ValueError(f"unknown column(s) {unknown}; expected names from {list(COLUMNS)}")
        if "t" not in columns:
            raise ValueError("column 't' is required")
        n = len(np.atleast_1d(columns["t"]))
        data = np.full((n, len(COLUMNS)), np.nan)
        for key, values in columns.items():
            arr = np.asarray(values, dtype=np.float64)
            if arr.ndim == 0:
                arr = np.full(n, float(arr))
            if arr.shape != (n,):
                raise ValueError(f"column {key!r} has shape {arr.shape}, expected ({n},)")
            data[:, _COL_INDEX[key]] = arr
        sidecar = _make_sidecar(name, vehicle, test, sensors, notes=notes)
        return cls(
            name=name, vehicle=vehicle, test=test, sensors=sensors, data=data, sidecar=sidecar
        )

    def __len__(self) -> int:
        return int(self.data.shape[0])

    def __getitem__(self, column: str) -> np.ndarray:
        try:
            return self.data[:, _COL_INDEX[column]]
        except KeyError:
            raise KeyError(f"no column {column!r}; columns are {list(COLUMNS)}") from None

    @property
    def columns(self) -> dict[str, np.ndarray]:
        """Every column by name (views of `data`)."""
        return {name: self.data[:, i] for i, name in enumerate(COLUMNS)}

    @property
    def t(self) -> np.ndarray:
        return self.data[:, 0]

    @property
    def theta(self) -> np.ndarray:
        return self.data[:, 1]

    @property
    def alpha(self) -> np.ndarray:
        return self.data[:, 2]

    @property
    def L(self) -> np.ndarray:  # noqa: N802 - the model's name for the ladder length
        return self.data[:, 3]

    @property
    def payload(self) -> np.ndarray:
        return self.data[:, 4]

    @property
    def alpha_rate_cmd(self) -> np.ndarray:
        return self.data[:, 5]

    @property
    def pose(self) -> np.ndarray:
        """(n, 5) view: theta, alpha, L, payload, alpha_rate_cmd."""
        return self.data[:, 1:6]

    @property
    def y(self) -> np.ndarray:
        """(n, 16) view of the sensor channels in the order of the model outputs (NaN = empty)."""
        return self.data[:, _SENSOR_SLICE]

    @property
    def ladder_strain(self) -> np.ndarray:
        return self.data[:, -1]

    @property
    def has_value(self) -> np.ndarray:
        """(n, 16) bool: which sensor cells hold a reading."""
        have: np.ndarray = ~np.isnan(self.y)
        return have

    @property
    def sidecar_path(self) -> Path | None:
        if self.path is None:
            return None
        stem = _stem_path(Path(self.path))
        return stem.with_name(stem.name + ".json")


# ---------------------------------------------------------------------------------------------
# Paths


def _stem_path(path: Path) -> Path:
    """NAME for NAME.csv, NAME.csv.gz or NAME.json (same folder)."""
    name = path.name
    for ext in (".csv.gz", ".csv", ".json"):
        if name.endswith(ext):
            return path.with_name(name[: -len(ext)])
    return path


def recording_paths(path: str | os.PathLike[str]) -> tuple[Path, Path]:
    """(CSV path, sidecar path) of a recording given as NAME.csv, NAME.csv.gz, NAME.json or NAME.

    Both must exist; NAME.csv is preferred over NAME.csv.gz when both are there.
    """
    p = Path(path)
    name = p.name
    if name.endswith((".csv.gz", ".csv")):
        json_path = _stem_path(p).with_name(_stem_path(p).name + ".json")
        _require_file(p)
        if not json_path.exists():
            raise RecordingError(
                f"{json_path}: sidecar not found (a recording NAME.csv needs NAME.json beside it)"
            )
        _require_file(json_path)
        return p, json_path
    if name.endswith(".json"):
        _require_file(p)
        stem = _stem_path(p)
        for candidate in (
            stem.with_name(stem.name + ".csv"),
            stem.with_name(stem.name + ".csv.gz"),
        ):
            if candidate.exists():
                _require_file(candidate)
                return candidate, p
        raise RecordingError(
            f"{p}: no data file beside it (looked for {stem.name}.csv and {stem.name}.csv.gz)"
        )
    if p.suffix == "" or not p.exists():
        json_path = p.with_name(name + ".json")
        if json_path.exists():
            return recording_paths(json_path)
        if p.suffix == "":
            raise RecordingError(
                f"{p}: recording not found (looked for {name}.json, {name}.csv, {name}.csv.gz)"
            )
    raise RecordingError(f"{p}: not a recording path (expected NAME.csv, NAME.csv.gz or NAME.json)")


def _require_file(p: Path) -> None:
    if not p.exists():
        raise RecordingError(f"{p}: no such file")
    if p.is_dir():
        raise RecordingError(f"{p}: is a directory, expected a file")
    if not p.is_file():
        raise RecordingError(f"{p}: not a regular file")


# ---------------------------------------------------------------------------------------------
# Reading


def read_recording(path: str | os.PathLike[str]) -> Recording:
    """Read and validate a recording given as NAME.csv, NAME.csv.gz or NAME.json.

    Raises `RecordingError` with one line naming the file and, where it applies, the data row
    (1-based, counting data rows below the header; the file line is given too) and the column.
    """
    csv_path, json_path = recording_paths(path)
    sidecar = _read_sidecar(json_path)
    raw = _read_csv_bytes(csv_path)
    data = _parse_csv(raw, csv_path, sidecar["columns"], json_path)
    return Recording(
        name=_stem_path(csv_path).name,
        vehicle=sidecar["vehicle"],
        test=sidecar["test"],
        sensors=SensorSettings.from_sidecar(sidecar["sensors"], str(json_path)),
        data=data,
        sidecar=sidecar,
        path=csv_path,
    )


def _read_bytes(p: Path) -> bytes:
    limit = MAX_CSV_BYTES  # read at call time (tests lower it)
    try:
        size = p.stat().st_size
        if size > limit:
            raise RecordingError(
                f"{p}: {size} bytes, more than the {limit} bytes (MAX_CSV_BYTES) a recording "
                "may have"
            )
        return p.read_bytes()
    except OSError as exc:
        raise RecordingError(f"{p}: cannot read ({exc.strerror or exc})") from None


def _read_sidecar(p: Path) -> dict[str, Any]:
    sidecar = read_json(p, error=RecordingError)
    if not isinstance(sidecar, dict):
        raise RecordingError(f"{p}: the sidecar must be a JSON object")
    for key in ("format", "name", "vehicle", "test", "columns", "sensors"):
        if key not in sidecar:
            raise RecordingError(f"{p}: key '{key}' is missing")
    if sidecar["format"] != FORMAT:
        raise RecordingError(
            f"{p}: key 'format' is {_echo(sidecar['format'])}, expected {FORMAT!r}"
        )
    for key in ("name", "vehicle"):
        if not isinstance(sidecar[key], str) or not sidecar[key].strip():
            raise RecordingError(f"{p}: key '{key}' must be a non-empty string")
    if sidecar["test"] not in TEST_KINDS:
        raise RecordingError(
            f"{p}: key 'test' is {_echo(sidecar['test'])}, expected one of {', '.join(TEST_KINDS)}"
        )
    cols = sidecar["columns"]
    if not isinstance(cols, list) or not all(isinstance(c, str) for c in cols):
        raise RecordingError(f"{p}: key 'columns' must be a list of column names")
    if "units" in sidecar and not isinstance(sidecar["units"], dict):
        raise RecordingError(f"{p}: key 'units' must be an object")
    SensorSettings.from_sidecar(sidecar["sensors"], str(p))
    return sidecar


def _read_csv_bytes(p: Path) -> bytes:
    """The CSV content (decompressed if gzip), BOM removed, line ends normalised to \\n."""
    raw = _read_bytes(p)
    if not raw:
        raise RecordingError(f"{p}: file is empty (expected a header row and data rows)")
    if raw[:2] == b"\x1f\x8b":
        raw = _gunzip_bounded(raw, p, MAX_CSV_BYTES)
    elif p.name.endswith(".gz"):
        raise RecordingError(f"{p}: not a gzip file (name ends .gz but the content is not gzip)")
    if not raw.strip():
        raise RecordingError(f"{p}: file is empty (expected a header row and data rows)")
    if raw.startswith(b"\xef\xbb\xbf"):
        raw = raw[3:]
    if b"\r" in raw:
        raw = raw.replace(b"\r\n", b"\n").replace(b"\r", b"\n")
    rows = raw.count(b"\n") - (1 if raw.endswith(b"\n") else 0)  # lines below the header
    if rows > MAX_ROWS:
        raise RecordingError(
            f"{p}: {rows} data rows, more than the {MAX_ROWS} (MAX_ROWS) a recording may have"
        )
    return raw


def _gunzip_bounded(raw: bytes, p: Path, limit: int) -> bytes:
    """gzip.decompress that stops as soon as the output exceeds `limit` bytes (a small file can
    inflate to gigabytes); every member of a multi-member file is read."""
    out: list[bytes] = []
    total = 0
    data = raw
    try:
        while data:
            d = zlib.decompressobj(wbits=16 + zlib.MAX_WBITS)
            buf = data
            while not d.eof:
                chunk = d.decompress(buf, min(_INFLATE_PIECE, limit - total + 1))
                total += len(chunk)
                if not out and b"\n" not in chunk[:MAX_HEADER_BYTES]:
                    _check_header_length(chunk, p)
                if total > limit:
                    raise RecordingError(
                        f"{p}: inflates to more than {limit} bytes (MAX_CSV_BYTES), the most a "
                        "recording may have; refused before parsing"
                    )
                out.append(chunk)
                buf = d.unconsumed_tail
                if not chunk and not buf and not d.eof:
                    raise RecordingError(f"{p}: truncated gzip file (the stream ends early)")
            data = d.unused_data.lstrip(b"\x00")  # gzip allows zero padding between members
            if data and data[:2] != b"\x1f\x8b":
                raise RecordingError(f"{p}: corrupt gzip file (data after the end of the stream)")
    except zlib.error as exc:
        raise RecordingError(f"{p}: corrupt gzip file ({exc})") from None
    return b"".join(out)


def _check_header_length(raw: bytes, p: Path) -> None:
    if len(raw) > MAX_HEADER_BYTES and b"\n" not in raw[:MAX_HEADER_BYTES]:
        raise RecordingError(
            f"{p}: line 1: the header row is longer than {MAX_HEADER_BYTES} bytes "
            f"(MAX_HEADER_BYTES; expected {','.join(COLUMNS)})"
        )


def _decode(raw: bytes, p: Path, first_line: int) -> str:
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = first_line + raw[: exc.start].count(b"\n")
        raise RecordingError(f"{p}: file line {line}: not UTF-8 text") from None


def _loc(where: Path | str, row: int | None = None, col: int | None = None) -> str:
    """'FILE: data row R (file line R+1), column 'NAME' (col C)' from 0-based row and column."""
    out = str(where)
    if row is not None:
        out += f": data row {row + 1} (file line {row + 2})"
    if col is not None:
        name = COLUMNS[col] if 0 <= col < len(COLUMNS) else f"#{col + 1}"
        out += f", column '{name}' (col {col + 1})"
    return out


def _check_header(header: list[str], where: Path) -> None:
    expected = list(COLUMNS)
    if header == expected:
        return
    if header == [""]:
        raise RecordingError(f"{where}: line 1: empty header row (expected {','.join(COLUMNS)})")
    seen: set[str] = set()
    for i, name in enumerate(header):
        if name in seen:
            raise RecordingError(f"{where}: header, col {i + 1}: duplicate column {_echo(name)}")
        seen.add(name)
    for i, name in enumerate(header):
        if name not in _COL_INDEX:
            raise RecordingError(
                f"{where}: header, col {i + 1}: unknown column {_echo(name)} "
                f"(expected {','.join(COLUMNS)})"
            )
    for name in expected:
        if name not in seen:
            raise RecordingError(f"{where}: header: missing column '{name}'")
    for i, (got, want) in enumerate(zip(header, expected, strict=True)):
        if got != want:
            raise RecordingError(
                f"{where}: header, col {i + 1}: columns out of order: {_echo(got)} where '{want}' "
                f"belongs (expected {','.join(COLUMNS)})"
            )


def _parse_csv(raw: bytes, where: Path, sidecar_columns: list[str], json_path: Path) -> np.ndarray:
    _check_header_length(raw, where)
    header_line, _, body = raw.partition(b"\n")
    header = [h.strip() for h in _decode(header_line, where, 1).split(",")]
    _check_header(header, where)
    if sidecar_columns != header:
        for i in range(max(len(header), len(sidecar_columns))):
            got = header[i] if i < len(header) else None
            want = sidecar_columns[i] if i < len(sidecar_columns) else None
            if got != want:
                raise RecordingError(
                    f"{json_path}: key 'columns' disagrees with the header of {where.name}: "
                    f"col {i + 1} is {_echo(want)} in the sidecar but {_echo(got)} in the CSV"
                )
    body = body.rstrip(b"\n")
    n = 0 if body == b"" else body.count(b"\n") + 1
    if n < MIN_ROWS:
        raise RecordingError(
            f"{where}: too few rows: {n} data row(s), a recording needs at least {MIN_ROWS}"
        )
    data = _fast_parse(body, n)
    if data is None:
        data = _slow_parse(_decode(body, where, 2), where)
    _check_values(data, where)
    return data


def _fast_parse(body: bytes, n: int) -> np.ndarray | None:
    """Parse a well-formed body with numpy; None if anything looks off (the slow path explains)."""
    # Only digits, exponent, sign, point, comma and newline: no "nan"/"inf" text, no spaces.
    if body.translate(None, _FAST_CHARS) or b"\n\n" in body:
        return None
    # Empty cells become "nan" (two passes fill runs of them); an empty first cell (t) stays
    # empty, so loadtxt fails and the slow path names it.
    s = body.replace(b",,", b",nan,")
    if b",," in s:
        s = s.replace(b",,", b",nan,")
    s = s.replace(b",\n", b",nan\n")
    if s.endswith(b","):
        s += b"nan"
    try:
        data = np.loadtxt(
            io.BytesIO(s), delimiter=",", comments=None, dtype=np.float64, ndmin=2, encoding="ascii"
        )
    except ValueError:
        return None
    if data.shape != (n, len(COLUMNS)):
        return None
    return data


def _slow_parse(body: str, where: Path) -> np.ndarray:
    """Cell-by-cell parse that names the first bad row and column."""
    ncol = len(COLUMNS)
    rows: list[list[float]] = []
    for r, line in enumerate(body.split("\n")):
        cells = line.split(",")
        if len(cells) != ncol:
            if not line.strip():
                raise RecordingError(f"{_loc(where, r)}: empty line (expected {ncol} cells)")
            raise RecordingError(f"{_loc(where, r)}: {len(cells)} cells, the header has {ncol}")
        values = []
        for c, cell in enumerate(cells):
            s = cell.strip()
            if not s:
                values.append(math.nan)
            elif _NUMBER.fullmatch(s):
                v = float(s)
                if not math.isfinite(v):
                    raise RecordingError(f"{_loc(where, r, c)}: {_echo(s)} is out of range")
                values.append(v)
            elif s.lower().lstrip("+-") in _NAN_INF:
                raise RecordingError(
                    f"{_loc(where, r, c)}: {_echo(s)} is not allowed "
                    "(leave the cell empty where a sensor has no sample)"
                )
            else:
                raise RecordingError(f"{_loc(where, r, c)}: not a number: {_echo(s)}")
        rows.append(values)
    return np.array(rows, dtype=np.float64)


def _num(x: float) -> str:
    return repr(float(x))


def _first(mask: np.ndarray) -> tuple[int, int] | None:
    """(row, col) of the first True in a 2-D mask, in file order; None if none."""
    hits = np.flatnonzero(mask)
    if hits.size == 0:
        return None
    r, c = divmod(int(hits[0]), mask.shape[1])
    return r, c


def _check_values(data: np.ndarray, where: Path | str) -> None:
    """Checks on parsed values shared by reading and writing (row/col as in the file)."""
    hit = _first(np.isinf(data))
    if hit:
        raise RecordingError(
            f"{_loc(where, *hit)}: value out of range (reads as {_num(data[hit])})"
        )
    npose = len(POSE_COLUMNS)
    hit = _first(np.isnan(data[:, :npose]))
    if hit:
        raise RecordingError(
            f"{_loc(where, *hit)}: empty cell in a pose column "
            f"({', '.join(POSE_COLUMNS)} must have a value on every row)"
        )
    t = data[:, 0]
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        r = int(bad[0]) + 1
        raise RecordingError(
            f"{_loc(where, r, 0)}: t = {_num(t[r])} s is not greater than the previous row's "
            f"t = {_num(t[r - 1])} s (t must strictly increase)"
        )
    late = np.flatnonzero(t - t[0] > MAX_DURATION_S)
    if late.size:
        r = int(late[0])
        raise RecordingError(
            f"{_loc(where, r, 0)}: t = {_num(t[r])} s is more than {MAX_DURATION_S:g} s "
            f"(MAX_DURATION_S) after the first row's t = {_num(t[0])} s: a recording spans at "
            "most a day"
        )
    checks = (
        (1, THETA_LIMIT, "theta"),
        (2, ALPHA_LIMIT, "alpha"),
        (5, ALPHA_RATE_LIMIT, "alpha_rate_cmd"),
    )
    for col, limit, name in checks:
        bad = np.flatnonzero(np.abs(data[:, col]) > limit)
        if bad.size:
            r = int(bad[0])
            unit = "rad/s" if name == "alpha_rate_cmd" else "rad"
            raise RecordingError(
                f"{_loc(where, r, col)}: {name} = {_num(data[r, col])} is beyond "
                f"+-{limit:.3g} {unit}: this looks like degrees, radians ({unit}) are required"
            )
    incl = slice(npose + len(SCALE_CHANNELS), npose + len(SENSOR_CHANNELS))
    with np.errstate(invalid="ignore"):
        hit = _first(np.abs(data[:, incl]) > INCL_LIMIT)
    if hit:
        r, c = hit[0], hit[1] + incl.start
        raise RecordingError(
            f"{_loc(where, r, c)}: inclinometer reading {_num(data[r, c])} is beyond "
            f"+-{INCL_LIMIT} rad: this looks like degrees, radians are required"
        )
    bad = np.flatnonzero(data[:, 3] <= 0)
    if bad.size:
        r = int(bad[0])
        raise RecordingError(
            f"{_loc(where, r, 3)}: ladder length L = {_num(data[r, 3])} m must be > 0"
        )
    bad = np.flatnonzero(data[:, 4] < 0)
    if bad.size:
        r = int(bad[0])
        raise RecordingError(f"{_loc(where, r, 4)}: payload = {_num(data[r, 4])} kg must be >= 0")


# ---------------------------------------------------------------------------------------------
# Writing


def _make_sidecar(
    name: str,
    vehicle: str,
    test: str,
    sensors: SensorSettings,
    *,
    base: dict[str, Any] | None = None,
    notes: str | None = None,
) -> dict[str, Any]:
    base = base or {}
    out = {
        "format": FORMAT,
        "name": name,
        "vehicle": vehicle,
        "test": test,
        "columns": list(COLUMNS),
        "units": copy.deepcopy(base.get("units", DEFAULT_UNITS)),
        "sensors": sensors.to_sidecar(base.get("sensors")),
        "notes": base.get("notes", "") if notes is None else notes,
    }
    for key, value in base.items():  # keep anything else a sidecar carried
        out.setdefault(key, copy.deepcopy(value))
    return out


def _time_format(t: np.ndarray) -> str:
    """%.3f as in the shared files, or more decimals when the times need them."""
    for decimals in (3, 6, 9):
        rounded = np.round(t, decimals)
        if np.all(np.abs(rounded - t) <= 1e-6 * 10.0**-decimals) and np.all(np.diff(rounded) > 0):
            return f"%.{decimals}f"
    return "%.17g"


def format_csv(data: np.ndarray) -> str:
    """The CSV text of a recording's data (header, rows, empty cells for NaN, final newline)."""
    fmts = list(_FORMATS)
    fmts[0] = _time_format(data[:, 0])
    row_fmt = ",".join(fmts)
    # Python prints NaN as "nan" in every format used, and no number contains "nan".
    body = "\n".join(row_fmt % tuple(row) for row in data.tolist()).replace("nan", "")
    return ",".join(COLUMNS) + "\n" + body + "\n"


def write_recording(rec: Recording, path: str | os.PathLike[str]) -> tuple[Path, Path]:
    """Write `rec` as NAME.csv (or gzip-compressed NAME.csv.gz) and the sidecar NAME.json.

    The sidecar is `rec.sidecar` with `format`, `name` (NAME), `vehicle`, `test`, `columns`
    and `sensors` brought up to date. Returns (CSV path, sidecar path).
    """
    p = Path(path)
    if not p.name.endswith((".csv", ".csv.gz")):
        raise RecordingError(f"{p}: a recording is written as NAME.csv or NAME.csv.gz")
    stem = _stem_path(p)
    json_path = stem.with_name(stem.name + ".json")
    _check_values(rec.data, f"recording {rec.name!r} (in memory)")
    if len(rec) < MIN_ROWS:
        raise RecordingError(f"recording {rec.name!r}: too few rows to write ({len(rec)})")
    text = format_csv(rec.data).encode("utf-8")
    if p.name.endswith(".gz"):
        text = gzip.compress(text, compresslevel=6, mtime=0)
    sidecar = _make_sidecar(stem.name, rec.vehicle, rec.test, rec.sensors, base=rec.sidecar)
    atomic_write(p, text, error=RecordingError)
    atomic_write(json_path, json.dumps(sidecar, indent=2) + "\n", error=RecordingError)
    return p, json_path

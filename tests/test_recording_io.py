"""Recording I/O: malformed files give one clear line; round trips; every shared recording reads."""

from __future__ import annotations

import copy
import gzip
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from ladder_fast.io.recording import (
    COLUMNS,
    FORMAT,
    INCL_CHANNELS,
    SCALE_CHANNELS,
    Recording,
    RecordingError,
    SensorSettings,
    format_csv,
    read_recording,
    recording_paths,
    write_recording,
)
from ladder_fast.io.sensors import sample_mask
from ladder_fast.io.vehicles import bundled_recording, list_bundled

SOURCE = "alpha_sweep_clean"
N_ROWS = 40  # enough rows for scale samples at data rows 3, 15, 27, 39


@pytest.fixture(scope="module")
def source() -> tuple[list[str], dict]:
    """Header plus the first N_ROWS data rows of a real recording, and its sidecar."""
    path = bundled_recording(SOURCE)
    lines = gzip.decompress(path.read_bytes()).decode().splitlines()
    sidecar = json.loads(path.with_name(f"{SOURCE}.json").read_text())
    return lines[: N_ROWS + 1], sidecar


@dataclass
class Files:
    """What a test case writes: CSV lines (or raw bytes) and the sidecar (or raw text)."""

    lines: list[str]
    sidecar: dict
    csv_bytes: bytes | None = None
    json_text: str | None = None
    write_csv: bool = True
    write_json: bool = True
    gz: bool = True
    read: str = "csv"  # which path to hand to read_recording: "csv", "json" or a file name
    extra: dict = field(default_factory=dict)

    def materialise(self, folder: Path, name: str = "rec") -> Path:
        csv_path = folder / (f"{name}.csv.gz" if self.gz else f"{name}.csv")
        json_path = folder / f"{name}.json"
        if self.write_csv:
            raw = self.csv_bytes
            if raw is None:
                raw = ("\n".join(self.lines) + "\n").encode()
                if self.gz:
                    raw = gzip.compress(raw)
            csv_path.write_bytes(raw)
        if self.write_json:
            text = self.json_text
            if text is None:
                text = json.dumps(self.sidecar, indent=2) + "\n"
            json_path.write_text(text)
        if self.read == "csv":
            return csv_path
        if self.read == "json":
            return json_path
        return folder / self.read


def cell(f: Files, row: int, column: str, value: str) -> None:
    """Set one cell; row counts data rows from 1 (file line row + 1)."""
    cells = f.lines[row].split(",")
    cells[COLUMNS.index(column)] = value
    f.lines[row] = ",".join(cells)


def column_map(f: Files, column: str, fn: Callable[[float], float], fmt: str) -> None:
    for r in range(1, len(f.lines)):
        cells = f.lines[r].split(",")
        i = COLUMNS.index(column)
        cells[i] = fmt % fn(float(cells[i]))
        f.lines[r] = ",".join(cells)


def header(f: Files, names: list[str]) -> None:
    f.lines[0] = ",".join(names)


def swapped(names, a: str, b: str) -> list[str]:
    names = list(names)
    i, j = names.index(a), names.index(b)
    names[i], names[j] = names[j], names[i]
    return names


def drop_column(f: Files, column: str) -> None:
    i = COLUMNS.index(column)
    for r in range(len(f.lines)):
        cells = f.lines[r].split(",")
        del cells[i]
        f.lines[r] = ",".join(cells)
    f.sidecar["columns"] = [c for c in f.sidecar["columns"] if c != column]


def _gz_of(f: Files) -> bytes:
    return gzip.compress(("\n".join(f.lines) + "\n").encode())


def _set(path: str, value):
    def apply(f: Files) -> None:
        *parents, last = path.split(".")
        d = f.sidecar
        for k in parents:
            d = d[k]
        if value is _DELETE:
            del d[last]
        else:
            d[last] = value

    return apply


_DELETE = object()

# (id, mutation, substrings the message must contain). "{csv}"/"{json}" stand for the file names.
CASES: list[tuple[str, Callable[[Files], None], list[str]]] = [
    # header
    ("missing_column", lambda f: drop_column(f, "FO_FL"), ["{csv}", "missing column 'FO_FL'"]),
    (
        "unknown_column",
        lambda f: header(f, [("FO_XX" if c == "FO_RR" else c) for c in COLUMNS]),
        ["{csv}", "col 7", "unknown column 'FO_XX'"],
    ),
    (
        "misordered_columns",
        lambda f: header(f, swapped(COLUMNS, "phi1", "phi2")),
        ["{csv}", "col 15", "out of order", "'phi2'", "'phi1'"],
    ),
    (
        "duplicate_column",
        lambda f: header(f, [("FO_RR" if c == "FO_RL" else c) for c in COLUMNS]),
        ["{csv}", "col 8", "duplicate column 'FO_RR'"],
    ),
    ("empty_header", lambda f: header(f, [""]), ["{csv}", "line 1", "empty header"]),
    (
        "sidecar_columns_disagree",
        _set("columns", swapped(COLUMNS, "psi1", "psi2")),
        ["{json}", "key 'columns'", "col 19", "'psi2'", "'psi1'"],
    ),
    # cells
    (
        "non_numeric",
        lambda f: cell(f, 5, "theta", "abc"),
        ["data row 5", "column 'theta'", "'abc'"],
    ),
    (
        "two_points",
        lambda f: cell(f, 6, "L", "29.0.0"),
        ["data row 6", "column 'L'", "not a number"],
    ),
    ("quoted", lambda f: cell(f, 2, "t", '"0.100"'), ["data row 2", "column 't'", "not a number"]),
    ("nan_text", lambda f: cell(f, 3, "FO_RR", "nan"), ["data row 3", "column 'FO_RR'", "'nan'"]),
    ("inf_text", lambda f: cell(f, 4, "phi1", "-inf"), ["data row 4", "column 'phi1'", "'-inf'"]),
    ("NaN_text", lambda f: cell(f, 8, "payload", "NaN"), ["data row 8", "column 'payload'"]),
    ("overflow", lambda f: cell(f, 6, "psi1", "1e999"), ["data row 6", "column 'psi1'", "range"]),
    ("empty_t", lambda f: cell(f, 2, "t", ""), ["data row 2", "column 't'", "pose column"]),
    ("empty_alpha", lambda f: cell(f, 7, "alpha", ""), ["data row 7", "column 'alpha'", "pose"]),
    (
        "empty_rate",
        lambda f: cell(f, 40, "alpha_rate_cmd", ""),
        ["data row 40", "file line 41", "column 'alpha_rate_cmd'"],
    ),
    (
        "short_row",
        lambda f: f.lines.__setitem__(6, f.lines[6].rsplit(",", 1)[0]),
        ["data row 6", "22 cells"],
    ),
    ("long_row", lambda f: f.lines.__setitem__(6, f.lines[6] + ",1"), ["data row 6", "24 cells"]),
    ("blank_line", lambda f: f.lines.insert(11, ""), ["data row 11", "empty line"]),
    ("latin1_byte", lambda f: cell(f, 9, "FO_RR", "4\xe90"), ["data row 9", "FO_RR"]),
    # time
    (
        "t_repeated",
        lambda f: cell(f, 10, "t", f.lines[9].split(",")[0]),
        ["data row 10", "column 't'", "strictly increase"],
    ),
    (
        "t_decreasing",
        lambda f: cell(f, 20, "t", "0.500"),
        ["data row 20", "column 't'", "increase"],
    ),
    # degrees where radians are required
    (
        "theta_degrees",
        lambda f: cell(f, 12, "theta", "90.000000"),
        ["data row 12", "'theta'", "degrees"],
    ),
    (
        "theta_column_degrees",
        lambda f: column_map(f, "theta", lambda v: math.degrees(v) + 7.0, "%.6f"),
        ["data row 1", "'theta'", "degrees"],
    ),
    (
        "alpha_degrees",
        lambda f: column_map(f, "alpha", math.degrees, "%.6f"),
        ["data row 1", "column 'alpha'", "degrees"],
    ),
    (
        "incl_degrees",
        lambda f: cell(f, 8, "psi1", "5.431000e-01"),
        ["data row 8", "'psi1'", "degrees"],
    ),
    (
        "rate_degrees",
        lambda f: cell(f, 5, "alpha_rate_cmd", "3.000000"),
        ["data row 5", "'alpha_rate_cmd'", "degrees"],
    ),
    (
        "t_last_1e300",
        lambda f: cell(f, N_ROWS, "t", "1e300"),
        [f"data row {N_ROWS}", "column 't'", "MAX_DURATION_S"],
    ),
    (
        "t_span_beyond_a_day",
        lambda f: cell(f, N_ROWS, "t", "86400.5"),
        [f"data row {N_ROWS}", "column 't'", "86400"],
    ),
    (
        "sidecar_resolution_1e300",
        _set("sensors.scales.resolution_kg", 1e300),
        ["{json}", "key 'sensors.scales.resolution_kg'", "limit"],
    ),
    (
        "sidecar_incl_resolution_huge",
        _set("sensors.inclinometers.resolution", 3.0),
        ["{json}", "key 'sensors.inclinometers.resolution'", "limit"],
    ),
    (
        "sidecar_integer_10_400",
        lambda f: setattr(
            f,
            "json_text",
            json.dumps(f.sidecar).replace('"period": 1.2', '"period": 1' + "0" * 400),
        ),
        ["{json}", "key 'sensors.scales.period'", "finite"],
    ),
    (
        "sidecar_integer_5000_digits",
        lambda f: setattr(
            f,
            "json_text",
            json.dumps(f.sidecar).replace('"period": 1.2', '"period": 1' + "0" * 5000),
        ),
        ["{json}", "key 'sensors.scales.period'", "finite"],
    ),
    (
        "sidecar_nested_100000_deep",
        lambda f: setattr(f, "json_text", "[" * 100_000 + "]" * 100_000),
        ["{json}", "nested too deeply"],
    ),
    ("L_zero", lambda f: cell(f, 4, "L", "0.0000"), ["data row 4", "column 'L'", "> 0"]),
    ("payload_negative", lambda f: cell(f, 4, "payload", "-10.0"), ["data row 4", "'payload'"]),
    # sidecar
    ("format_wrong", _set("format", "ladder-recording/2"), ["{json}", "key 'format'", FORMAT]),
    ("missing_vehicle", _set("vehicle", _DELETE), ["{json}", "key 'vehicle' is missing"]),
    ("missing_columns_key", _set("columns", _DELETE), ["{json}", "key 'columns' is missing"]),
    ("missing_sensors", _set("sensors", _DELETE), ["{json}", "key 'sensors' is missing"]),
    (
        "missing_scale_period",
        _set("sensors.scales.period", _DELETE),
        ["{json}", "key 'sensors.scales.period' is missing"],
    ),
    (
        "negative_resolution",
        _set("sensors.inclinometers.resolution", -4e-5),
        ["{json}", "sensors.inclinometers.resolution", "> 0"],
    ),
    (
        "plate_weight_text",
        _set("sensors.scales.plate_weight", "490 N"),
        ["{json}", "sensors.scales.plate_weight", "number"],
    ),
    ("unknown_test", _set("test", "wobble"), ["{json}", "key 'test'", "'wobble'", "sweep"]),
    ("vehicle_not_text", _set("vehicle", 7), ["{json}", "key 'vehicle'"]),
    (
        "sidecar_not_json",
        lambda f: setattr(f, "json_text", '{"format": "ladder-recording/1",\n  "name": }'),
        ["{json}", "not valid JSON", "line 2"],
    ),
    ("sidecar_not_object", lambda f: setattr(f, "json_text", "[1, 2]"), ["{json}", "JSON object"]),
    ("sidecar_empty", lambda f: setattr(f, "json_text", ""), ["{json}", "empty"]),
    ("sidecar_missing", lambda f: setattr(f, "write_json", False), ["{json}", "sidecar not found"]),
    # files
    (
        "csv_missing_from_json",
        lambda f: (setattr(f, "write_csv", False), setattr(f, "read", "json")),
        ["{json}", "no data file", "rec.csv.gz"],
    ),
    ("csv_missing", lambda f: setattr(f, "write_csv", False), ["{csv}", "no such file"]),
    ("empty_file", lambda f: setattr(f, "csv_bytes", b""), ["{csv}", "empty"]),
    ("empty_gzip", lambda f: setattr(f, "csv_bytes", gzip.compress(b"")), ["{csv}", "empty"]),
    ("header_only", lambda f: f.lines.__delitem__(slice(1, None)), ["{csv}", "too few rows", "0"]),
    ("one_row", lambda f: f.lines.__delitem__(slice(2, None)), ["{csv}", "too few rows", "1"]),
    (
        "truncated_gzip",
        lambda f: setattr(f, "csv_bytes", _gz_of(f)[: len(_gz_of(f)) // 2]),
        ["{csv}", "truncated gzip"],
    ),
    (
        "corrupt_gzip",
        lambda f: setattr(f, "csv_bytes", _gz_of(f)[:40] + b"\x00" * 200 + _gz_of(f)[240:]),
        ["{csv}", "gzip"],
    ),
    (
        "not_gzip",
        lambda f: setattr(f, "csv_bytes", ("\n".join(f.lines) + "\n").encode()),
        ["{csv}", "not a gzip file"],
    ),
    (
        "binary",
        lambda f: (setattr(f, "gz", False), setattr(f, "csv_bytes", b"\xff\xfe\x00\x01garbage\n")),
        ["{csv}", "line 1", "not UTF-8"],
    ),
    ("wrong_extension", lambda f: setattr(f, "read", "rec.txt"), ["rec.txt", "not a recording"]),
    ("bare_name_missing", lambda f: setattr(f, "read", "other"), ["other", "not found"]),
]


@pytest.mark.parametrize(("mutate", "expected"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_malformed_recording_names_file_row_column(source, tmp_path, mutate, expected):
    lines, sidecar = source
    f = Files(lines=list(lines), sidecar=copy.deepcopy(sidecar))
    mutate(f)
    path = f.materialise(tmp_path)
    csv_name = "rec.csv.gz" if f.gz else "rec.csv"
    with pytest.raises(RecordingError) as info:
        read_recording(path)
    message = str(info.value)
    assert isinstance(info.value, ValueError)
    assert "\n" not in message, message
    for part in expected:
        part = part.replace("{csv}", csv_name).replace("{json}", "rec.json")
        assert part in message, f"{part!r} not in {message!r}"
    if "data row" in message:
        assert csv_name in message


def test_directory_instead_of_file(source, tmp_path):
    lines, sidecar = source
    (tmp_path / "rec.csv").mkdir()
    (tmp_path / "rec.json").write_text(json.dumps(sidecar))
    with pytest.raises(RecordingError, match=r"rec\.csv: is a directory"):
        read_recording(tmp_path / "rec.csv")


@pytest.mark.parametrize(
    "variant",
    ["crlf", "bom", "trailing_blank_lines", "plain_csv", "spaces_around_cells", "read_json"],
)
def test_tolerated_variants_read_the_same(source, tmp_path, variant):
    lines, sidecar = source
    reference = Files(lines=list(lines), sidecar=sidecar).materialise(tmp_path / "ref")
    f = Files(lines=list(lines), sidecar=sidecar)
    text = "\n".join(lines) + "\n"
    if variant == "crlf":
        f.csv_bytes = gzip.compress(text.replace("\n", "\r\n").encode())
    elif variant == "bom":
        f.csv_bytes = gzip.compress(("\ufeff" + text).encode())
    elif variant == "trailing_blank_lines":
        f.csv_bytes = gzip.compress((text + "\n\n").encode())
    elif variant == "plain_csv":
        f.gz = False
    elif variant == "spaces_around_cells":
        f.lines = [lines[0]] + [row.replace(",", " , ") for row in lines[1:]]
    elif variant == "read_json":
        f.read = "json"
    path = f.materialise(tmp_path / "v")
    a = read_recording(reference)
    b = read_recording(path)
    np.testing.assert_array_equal(a.data, b.data)


@pytest.fixture(autouse=True)
def _folders(tmp_path):
    (tmp_path / "ref").mkdir()
    (tmp_path / "v").mkdir()


def test_pair_found_from_either_name(tmp_path):
    csv_path = bundled_recording(SOURCE)
    json_path = csv_path.with_name(f"{SOURCE}.json")
    bare = csv_path.with_name(SOURCE)
    for given in (csv_path, json_path, bare):
        assert recording_paths(given) == (csv_path, json_path)
    a, b, c = (read_recording(p) for p in (csv_path, json_path, bare))
    assert a.name == b.name == c.name == SOURCE
    np.testing.assert_array_equal(a.data, b.data)
    np.testing.assert_array_equal(a.data, c.data)


@pytest.mark.parametrize("name", list_bundled())
@pytest.mark.parametrize("suffix", [".csv.gz", ".csv"])
def test_round_trip_of_bundled_recording(tmp_path, name, suffix):
    rec = read_recording(bundled_recording(name))
    out_csv, out_json = write_recording(rec, tmp_path / f"copy{suffix}")
    assert out_json == tmp_path / "copy.json"
    back = read_recording(out_csv)
    np.testing.assert_array_equal(back.data, rec.data)  # NaN where NaN, bit for bit elsewhere
    assert (back.vehicle, back.test, back.sensors) == (rec.vehicle, rec.test, rec.sensors)
    assert back.name == "copy"
    side = dict(back.sidecar, name=rec.sidecar["name"])
    assert side == rec.sidecar
    # Same number formatting as the shared files: the text is identical.
    original = gzip.decompress(bundled_recording(name).read_bytes()).decode()
    raw = out_csv.read_bytes()
    assert (gzip.decompress(raw) if suffix == ".csv.gz" else raw).decode() == original


def test_round_trip_of_a_recording_built_in_memory(tmp_path):
    t = np.arange(0, 5.0, 0.0005)  # finer than the files' %.3f: more decimals are written
    n = len(t)
    rng = np.random.default_rng(1)
    sensors = SensorSettings(1.2, 10.0, 490.0, 0.1, 4e-5)
    columns = {
        "t": t,
        "theta": np.linspace(0, 1, n),
        "alpha": 0.7,
        "L": 20.0,
        "payload": 90.0,
        "alpha_rate_cmd": 0.0,
        "FO_RR": np.where(np.arange(n) % 7 == 0, 98.1 * rng.integers(0, 500, n), np.nan),
        "phi1": 4e-5 * rng.integers(-100, 100, n),
        "ladder_strain": np.round(rng.normal(0, 1, n), 2),
    }
    rec = Recording.from_columns("mem", columns, sensors, vehicle="alpha", test="impulse")
    path, _ = write_recording(rec, tmp_path / "mem.csv.gz")
    back = read_recording(path)
    assert np.array_equal(np.isnan(back.data), np.isnan(rec.data))
    # To the files' precision: theta, alpha 1e-6 rad; angles 7 significant digits; t exact.
    np.testing.assert_allclose(back.data, rec.data, rtol=1e-6, atol=5e-7)
    np.testing.assert_allclose(back.t, rec.t, rtol=0, atol=1e-12)
    assert back.sidecar["format"] == FORMAT and back.sidecar["columns"] == list(COLUMNS)


def test_write_refuses_bad_data(tmp_path):
    rec = read_recording(bundled_recording(SOURCE))
    bad = Recording(rec.name, rec.vehicle, rec.test, rec.sensors, rec.data.copy(), rec.sidecar)
    bad.data[5, 0] = bad.data[4, 0]
    with pytest.raises(RecordingError, match=r"data row 6.*column 't'"):
        write_recording(bad, tmp_path / "bad.csv")
    with pytest.raises(RecordingError, match="NAME.csv"):
        write_recording(rec, tmp_path / "bad.txt")
    assert not (tmp_path / "bad.csv").exists()


def test_recording_views_and_columns():
    rec = read_recording(bundled_recording(SOURCE))
    assert rec.y.shape == (len(rec), 16) and rec.pose.shape == (len(rec), 5)
    np.testing.assert_array_equal(rec.columns["FO_RR"], rec["FO_RR"])
    np.testing.assert_array_equal(rec.pose[:, 0], rec.theta)
    assert rec.has_value.shape == rec.y.shape
    with pytest.raises(KeyError, match="no column"):
        rec["FO_XX"]


def test_reads_a_36k_row_file_well_under_a_second(tmp_path):
    rec = read_recording(bundled_recording(SOURCE))
    data = np.vstack([rec.data] * 10)
    data[:, 0] = np.arange(len(data)) * 0.1
    big = Recording("big", rec.vehicle, rec.test, rec.sensors, data, rec.sidecar)
    path, _ = write_recording(big, tmp_path / "big.csv.gz")
    best = math.inf
    for _ in range(3):
        start = time.perf_counter()
        back = read_recording(path)
        best = min(best, time.perf_counter() - start)
    assert len(back) == 36010
    assert best < 1.0, f"reading 36k rows took {best:.2f} s"


def test_format_csv_writes_empty_cells_for_nan():
    rec = read_recording(bundled_recording(SOURCE))
    text = format_csv(rec.data[:3])
    first = text.splitlines()[1]
    assert first.startswith("0.000,0.000000,0.959931,29.0000,180.0,0.000000,,,,,,,,,")
    assert first.endswith(",")  # empty ladder_strain
    assert "nan" not in text


def test_every_shared_recording_reads(shared_recording_path):
    rec = read_recording(shared_recording_path)
    assert rec.name == shared_recording_path.stem
    assert rec.vehicle == "alpha"
    assert rec.test in ("sweep", "liftoff", "impulse")
    assert not np.isnan(rec.data[:, :6]).any()
    assert np.all(np.diff(rec.t) > 0)
    have = rec.has_value
    scale_rows = np.flatnonzero(have[:, 0])
    # One scale sample per scale_period, all eight scales together, at the recording's phase.
    assert np.all(have[:, : len(SCALE_CHANNELS)] == have[:, :1])
    phase = rec.t[scale_rows[0]] - rec.t[0]
    np.testing.assert_array_equal(have[:, 0], sample_mask(rec.t, rec.sensors.scale_period, phase))
    # Inclinometers on every row: the file's rows are the inclinometer ticks.
    assert have[:, len(SCALE_CHANNELS) :].all()
    assert np.allclose(np.diff(rec.t), rec.sensors.incl_period)
    assert np.isnan(rec.ladder_strain).all() == (rec.test != "impulse")
    assert len(INCL_CHANNELS) == 8


def test_dotted_names_keep_their_stem(tmp_path):
    rec = read_recording(bundled_recording(SOURCE))
    csv_path, json_path = write_recording(rec, tmp_path / "run.v2.csv.gz")
    assert json_path == tmp_path / "run.v2.json"
    back = read_recording(json_path)
    assert back.name == "run.v2" and back.sidecar_path == json_path


# ---------------------------------------------------------------------------------------------
# Vehicle files and bundled data


def test_vehicle_search_order(tmp_path):
    from ladder_fast.io.vehicles import VehicleNotFoundError, bundled_vehicle, find_vehicle

    runs = tmp_path / "runs"
    runs.mkdir()
    rec = runs / "r.json"
    # Nothing beside the recording: the bundled vehicle.
    assert find_vehicle(name="alpha", recording_path=rec) == bundled_vehicle("alpha")
    # ../vehicles/ beats the bundled one, the recording's own folder beats both.
    (tmp_path / "vehicles").mkdir()
    (tmp_path / "vehicles" / "alpha.toml").write_text("x")
    assert find_vehicle(name="alpha", recording_path=rec) == tmp_path / "vehicles" / "alpha.toml"
    (runs / "alpha.toml").write_text("x")
    assert find_vehicle(name="alpha", recording_path=rec) == runs / "alpha.toml"
    # --vehicle wins, as a path or as a name.
    other = tmp_path / "other.toml"
    other.write_text("x")
    assert find_vehicle(other, name="alpha", recording_path=rec) == other
    assert find_vehicle("alpha") == bundled_vehicle("alpha")
    with pytest.raises(VehicleNotFoundError) as info:
        find_vehicle(name="beta", recording_path=rec, source="r.json key 'vehicle'")
    message = str(info.value)
    assert "'beta'" in message and "r.json key 'vehicle'" in message
    assert (
        str(runs / "beta.toml") in message and str(tmp_path / "vehicles" / "beta.toml") in message
    )
    with pytest.raises(VehicleNotFoundError, match="plain name"):
        find_vehicle(name="../alpha", recording_path=rec)
    with pytest.raises(VehicleNotFoundError, match="no such file"):
        find_vehicle(tmp_path / "missing.toml")


def test_bundled_data():
    from ladder_fast.io.vehicles import bundled_vehicle, list_bundled_vehicles

    assert list_bundled() == [
        "alpha_impulse_mode",
        "alpha_liftoff_p120",
        "alpha_liftoff_p150",
        "alpha_sweep_clean",
    ]
    assert list_bundled_vehicles() == ["alpha"]
    for name in list_bundled():
        path = bundled_recording(name)
        assert path.name == f"{name}.csv.gz" and read_recording(path).vehicle == "alpha"
    assert bundled_vehicle("alpha").read_text().startswith('# Vehicle "alpha"')
    with pytest.raises(ValueError, match="alpha_sweep_clean"):
        bundled_recording("nope")


def test_bundled_files_equal_the_shared_ones(shared_dir):
    from ladder_fast.io.vehicles import bundled_vehicle

    assert (
        bundled_vehicle("alpha").read_bytes() == (shared_dir / "vehicles/alpha.toml").read_bytes()
    )
    for name in list_bundled():
        path = bundled_recording(name)
        assert path.read_bytes() == (shared_dir / "recordings" / path.name).read_bytes()


# ---------------------------------------------------------------------------------------------
# Limits before parsing: inflated size, rows; echoed cells cut to a readable length


def _write_pair(folder: Path, source, body: bytes, gz: bool = True) -> Path:
    lines, sidecar = source
    csv_path = folder / ("big.csv.gz" if gz else "big.csv")
    csv_path.write_bytes(gzip.compress(body, compresslevel=9) if gz else body)
    (folder / "big.json").write_text(json.dumps(sidecar))
    return csv_path


def test_gzip_that_inflates_beyond_the_cap_is_refused_before_parsing(source, tmp_path, monkeypatch):
    import ladder_fast.io.recording as recording

    lines, _ = source
    body = ("\n".join(lines[:1] + lines[1:2] * 200_000) + "\n").encode()  # about 30 MB
    assert len(body) > 20 * 2**20
    monkeypatch.setattr(recording, "MAX_CSV_BYTES", 4 * 2**20)
    path = _write_pair(tmp_path, source, body)
    assert path.stat().st_size < 2**20  # a small file that inflates 30 times over the cap
    started = time.perf_counter()
    with pytest.raises(RecordingError) as info:
        read_recording(path)
    assert time.perf_counter() - started < 2.0  # stopped at the cap, not after inflating it all
    message = str(info.value)
    assert "big.csv.gz" in message and str(4 * 2**20) in message and "MAX_CSV_BYTES" in message


def test_plain_csv_beyond_the_cap_and_too_many_rows(source, tmp_path, monkeypatch):
    import ladder_fast.io.recording as recording

    lines, _ = source
    body = ("\n".join(lines) + "\n").encode()
    monkeypatch.setattr(recording, "MAX_CSV_BYTES", 1000)
    with pytest.raises(RecordingError, match=r"big\.csv: \d+ bytes, more than the 1000 bytes"):
        read_recording(_write_pair(tmp_path, source, body, gz=False))
    monkeypatch.setattr(recording, "MAX_CSV_BYTES", 2**20)
    monkeypatch.setattr(recording, "MAX_ROWS", N_ROWS - 1)
    with pytest.raises(RecordingError, match=rf"{N_ROWS} data rows, more than the {N_ROWS - 1}"):
        read_recording(_write_pair(tmp_path, source, body))
    monkeypatch.setattr(recording, "MAX_ROWS", N_ROWS)
    assert len(read_recording(_write_pair(tmp_path, source, body))) == N_ROWS


def test_bounded_gunzip_reads_like_gzip(source, tmp_path):
    """Several gzip members (as `cat a.gz b.gz` makes) read as one file; a cut stream and
    trailing garbage are named."""
    lines, sidecar = source
    half = len(lines) // 2
    first = ("\n".join(lines[:half]) + "\n").encode()
    second = ("\n".join(lines[half:]) + "\n").encode()
    path = _write_pair(tmp_path, source, b"")
    path.write_bytes(gzip.compress(first) + gzip.compress(second))
    assert len(read_recording(path)) == N_ROWS
    whole = gzip.compress(first + second)
    path.write_bytes(whole[:-12])
    with pytest.raises(RecordingError, match="truncated gzip"):
        read_recording(path)
    path.write_bytes(whole + b"garbage")
    with pytest.raises(RecordingError, match="corrupt gzip"):
        read_recording(path)


@pytest.mark.parametrize(
    "mutate",
    [
        lambda f: header(f, ["x" * 50_000, *COLUMNS[1:]]),
        lambda f: cell(f, 7, "FO_RR", "y" * 100_000),
        lambda f: cell(f, 7, "FO_RR", "nan" + "0" * 100_000),
        _set("format", "z" * 100_000),
        _set("sensors.scales.period", ["w"] * 100_000),
    ],
    ids=["header_cell", "data_cell", "nan_cell", "sidecar_format", "sidecar_value"],
)
def test_echoed_cells_are_cut(source, tmp_path, mutate):
    lines, sidecar = source
    f = Files(lines=list(lines), sidecar=copy.deepcopy(sidecar), gz=False)
    mutate(f)
    with pytest.raises(RecordingError) as info:
        read_recording(f.materialise(tmp_path))
    message = str(info.value)
    assert len(message) < 250 + len(str(tmp_path)), message  # the path, the place and 40 chars
    assert "..." in message


def test_header_that_never_ends_is_refused_at_once(source, tmp_path):
    """The issue's 9.4 MB .csv.gz: one header cell of gigabytes. Refused after the first piece
    inflates, with a line of readable length (the cell is not echoed)."""
    import zlib

    c = zlib.compressobj(9, zlib.DEFLATED, 31)
    piece = b"x" * 2**24
    data = b"".join(c.compress(piece) for _ in range(16)) + c.compress(b"\n") + c.flush()
    path = _write_pair(tmp_path, source, b"")
    path.write_bytes(data)  # 256 MiB inflated, a few hundred kB on disk
    started = time.perf_counter()
    with pytest.raises(RecordingError) as info:
        read_recording(path)
    assert time.perf_counter() - started < 1.0
    message = str(info.value)
    assert "line 1" in message and "MAX_HEADER_BYTES" in message and len(message) < 400

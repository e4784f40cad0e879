"""The command line: bad input exits 2 with one line (no traceback); simulate end to end."""

from __future__ import annotations

import gzip
import json
import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import ladder_fast
import ladder_fast.cli as cli
import numpy as np
import pytest
from ladder_fast.cli import framework
from ladder_fast.io.io_safe import MAX_MESSAGE
from ladder_fast.io.recording import read_recording, write_recording
from ladder_fast.io.sensors import noise_by_channel, synthesize_recording
from ladder_fast.io.vehicles import bundled_recording, bundled_vehicle
from ladder_fast.model import replay
from ladder_fast.names import SENSOR_CHANNELS

PACKAGE_PARENT = Path(
    os.path.abspath(ladder_fast.__file__)
).parent.parent  # as imported, links kept


def run_cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    """`python -m ladder_fast ARGS` with the package the tests import."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(
        p for p in (str(PACKAGE_PARENT), env.get("PYTHONPATH")) if p
    )
    env.pop("LADDER_FAST_DEBUG", None)
    return subprocess.run(
        [sys.executable, "-m", "ladder_fast", *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )


class Inputs:
    """Writes the files a case needs into a folder."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder

    def file(self, name: str, text: str) -> str:
        p = self.folder / name
        p.write_text(text)
        return str(p)

    def params(self, obj) -> str:
        return self.file("params.json", obj if isinstance(obj, str) else json.dumps(obj))

    def recording(
        self,
        name: str = "rec",
        vehicle: str = "alpha",
        edit=None,
        sidecar_edit=None,
        sidecar_text: str | None = None,
        give: str = "json",
    ) -> str:
        """A 29-row piece of the bundled sweep as NAME.csv + NAME.json; returns the path of the
        file named by `give` ("json" or "csv")."""
        src = bundled_recording("alpha_sweep_clean")
        lines = gzip.decompress(src.read_bytes()).decode().splitlines()[:30]
        if edit:
            edit(lines)
        sidecar = json.loads(src.with_name("alpha_sweep_clean.json").read_text())
        sidecar["vehicle"] = vehicle
        text = json.dumps(sidecar)
        if sidecar_edit:
            text = sidecar_edit(sidecar, text)
        if sidecar_text is not None:
            text = sidecar_text
        csv = self.file(f"{name}.csv", "\n".join(lines) + "\n")
        sidecar_path = self.file(f"{name}.json", text)
        return csv if give == "csv" else sidecar_path

    def link(self, name: str, target: str, hard: bool = False) -> str:
        p = self.folder / name
        (os.link if hard else os.symlink)(target, p)
        return str(p)


def _t_backwards(lines: list[str]) -> None:
    cells = lines[12].split(",")
    cells[0] = "0.300"
    lines[12] = ",".join(cells)


def _last_t_huge(lines: list[str]) -> None:
    cells = lines[-1].split(",")
    cells[0] = "1e300"
    lines[-1] = ",".join(cells)


def _set_sensor(group: str, key: str, raw: str):
    """A sidecar edit writing `raw` (JSON text, e.g. 400 digits) as sensors.GROUP.KEY."""

    def edit(sidecar: dict, text: str) -> str:
        sidecar["sensors"][group][key] = "@@"
        return json.dumps(sidecar).replace('"@@"', raw)

    return edit


def _long_header_cell(size: int):
    def edit(lines: list[str]) -> None:
        lines[0] = "x" * size + lines[0][1:]

    return edit


REC = "alpha_sweep_clean"  # a bundled recording, given by name
POSE = ["simulate", "--vehicle", "alpha", "--pose", "0,45,20,0", "--dynamic"]
MC = ["montecarlo", "--vehicle", "alpha", "--samples", "10", "--theta-deg", "120"]
BIG = "1" + "0" * 400  # 10**400 as JSON or option text
Case = tuple[str, Callable[[Inputs], list[str]], list[str]]
BAD_INPUT: list[Case] = [
    ("missing_csv", lambda w: ["simulate", "missing.csv"], ["missing.csv", "no such"]),
    ("missing_json", lambda w: ["simulate", "missing.json"], ["missing.json"]),
    ("missing_gz", lambda w: ["simulate", "sub/missing.csv.gz"], ["missing.csv.gz"]),
    (
        "pose_three_numbers",
        lambda w: ["simulate", "--vehicle", "alpha", "--pose", "1,2,3"],
        ["--pose", "'1,2,3'", "4 numbers"],
    ),
    (
        "pose_not_numbers",
        lambda w: ["simulate", "--vehicle", "alpha", "--pose", "a,b,c,d"],
        ["--pose", "THETA_DEG 'a'"],
    ),
    (
        "pose_alpha_out_of_range",
        lambda w: ["simulate", "--vehicle", "alpha", "--pose", "0,95,20,0"],
        ["--pose", "ALPHA_DEG"],
    ),
    (
        "pose_negative_length",
        lambda w: ["simulate", "--vehicle", "alpha", "--pose", "0,45,-3,0"],
        ["--pose", "L -3"],
    ),
    (
        "pose_nan",
        lambda w: ["simulate", "--vehicle", "alpha", "--pose", "0,45,20,nan"],
        ["--pose", "PAYLOAD", "finite"],
    ),
    (
        "pose_negative_payload",
        lambda w: ["simulate", "--vehicle", "alpha", "--pose=-90,45,20,-5"],
        ["--pose", "PAYLOAD -5"],
    ),
    ("pose_without_vehicle", lambda w: ["simulate", "--pose", "0,45,20,0"], ["--vehicle"]),
    (
        "pose_and_recording",
        lambda w: ["simulate", REC, "--vehicle", "alpha", "--pose", "0,45,20,0"],
        ["not both"],
    ),
    ("nothing_to_simulate", lambda w: ["simulate"], ["RECORDING"]),
    ("params_missing", lambda w: ["simulate", REC, "--params", "nope.json"], ["nope.json"]),
    (
        "params_not_json",
        lambda w: ["simulate", REC, "--params", w.params('{"p": {"kL": 2e7,}}')],
        ["params.json", "not valid JSON", "line 1"],
    ),
    (
        "params_no_p",
        lambda w: ["simulate", REC, "--params", w.params({"cost": 1.0})],
        ["params.json", "key 'p'"],
    ),
    (
        "params_unknown_name",
        lambda w: ["simulate", REC, "--params", w.params({"p": {"kX": 1e6}})],
        ["params.json", "key 'p.kX'", "unknown parameter"],
    ),
    (
        "params_string_value",
        lambda w: ["simulate", REC, "--params", w.params({"p": {"kL": "2e7"}})],
        ["params.json", "key 'p.kL'", "number"],
    ),
    (
        "params_negative",
        lambda w: ["simulate", REC, "--params", w.params({"p": {"kT1": -1.0}})],
        ["params.json", "key 'p.kT1'", "> 0"],
    ),
    (
        "params_wrong_length",
        lambda w: ["simulate", REC, "--params", w.params({"p": [1.0, 2.0]})],
        ["params.json", "key 'p'", "10"],
    ),
    (
        "params_not_object",
        lambda w: ["simulate", REC, "--params", w.params({"p": "stiff"})],
        ["params.json", "key 'p'"],
    ),
    (
        "vehicle_unknown_name",
        lambda w: ["simulate", "--vehicle", "beta", "--pose", "0,45,20,0"],
        ["'beta'", "searched", "beta.toml"],
    ),
    (
        "vehicle_missing_file",
        lambda w: ["simulate", REC, "--vehicle", "/nonexistent/x.toml"],
        ["/nonexistent/x.toml", "no such file"],
    ),
    (
        "vehicle_of_sidecar_unknown",
        lambda w: ["simulate", w.recording(vehicle="beta")],
        ["'beta'", "rec.json key 'vehicle'", "searched"],
    ),
    (
        "recording_t_backwards",
        lambda w: ["simulate", w.recording(edit=_t_backwards)],
        ["rec.csv", "data row 12", "column 't'"],
    ),
    ("workers_zero", lambda w: ["simulate", REC, "--workers", "0"], ["--workers"]),
    ("workers_text", lambda w: ["simulate", REC, "--workers", "all"], ["--workers"]),
    ("unknown_option", lambda w: ["simulate", REC, "--frobnicate"], ["--frobnicate"]),
    ("unknown_command", lambda w: ["frobnicate"], ["frobnicate"]),
    ("no_command", lambda w: [], ["command"]),
    (
        "json_into_missing_folder",
        lambda w: ["simulate", REC, "--json", "no/such/dir/out.json"],
        ["--json", "does not exist"],
    ),
    (
        "out_into_missing_folder",
        lambda w: ["simulate", REC, "--out", "no/such/dir/out.csv"],
        ["--out", "does not exist"],
    ),
    (
        "plots_is_a_file",
        lambda w: ["simulate", REC, "--plots", w.file("figs", "x")],
        ["--plots", "not a folder"],
    ),
    # issue 10: bad input that used to be exit 1 "internal error", a MemoryError or a Rust abort
    (
        "sidecar_nested_100000_deep",
        lambda w: ["simulate", w.recording(sidecar_text="[" * 100_000 + "]" * 100_000)],
        ["rec.json", "nested too deeply"],
    ),
    (
        "sidecar_resolution_1e300",
        lambda w: [
            "simulate",
            w.recording(sidecar_edit=_set_sensor("scales", "resolution_kg", "1e300")),
        ],
        ["rec.json", "key 'sensors.scales.resolution_kg'"],
    ),
    (
        "sidecar_integer_10_400",
        lambda w: [
            "simulate",
            w.recording(sidecar_edit=_set_sensor("inclinometers", "period", BIG)),
        ],
        ["rec.json", "key 'sensors.inclinometers.period'"],
    ),
    (
        "params_integer_10_400",
        lambda w: ["simulate", REC, "--params", w.params('{"p": {"kL": ' + BIG + "}}")],
        ["params.json", "key 'p.kL'", "finite"],
    ),
    ("seed_negative", lambda w: ["simulate", REC, "--seed", "-1"], ["--seed", "-1", "2**64-1"]),
    (
        "seed_beyond_64_bits",
        lambda w: ["simulate", REC, "--seed", str(2**64)],
        ["--seed", "2**64-1"],
    ),
    ("seed_montecarlo_negative", lambda w: [*MC, "--seed", "-1"], ["--seed", "-1"]),
    ("montecarlo_payload_1e7", lambda w: [*MC, "--payload", "1e7"], ["--payload 1e+07 kg", "tips"]),
    ("montecarlo_samples_10_400", lambda w: [*MC[:4], BIG, *MC[5:]], ["--samples", "too large"]),
    ("montecarlo_theta_grid_1e12", lambda w: [*MC[:6], "0:1e12:1"], ["--theta-deg", "721"]),
    ("identify_popsize_1e8", lambda w: ["identify", REC, "--popsize", "100000000"], ["--popsize"]),
    ("workers_10_400", lambda w: ["simulate", REC, "--workers", BIG], ["--workers", "too large"]),
    ("workers_million", lambda w: ["simulate", REC, "--workers", "1000000"], ["--workers", "1024"]),
    ("duration_1e9", lambda w: [*POSE, "--duration", "1e9"], ["--duration 1e+09", "3600"]),
    ("duration_1e5", lambda w: [*POSE, "--duration", "1e5"], ["--duration 100000", "3600"]),
    ("duration_inf", lambda w: [*POSE, "--duration", "1e400"], ["--duration inf", "finite"]),
    ("dt_1e-12", lambda w: [*POSE, "--dt", "1e-12"], ["--dt 1e-12", "1000000"]),
    (
        "recording_last_t_1e300",
        lambda w: ["simulate", w.recording(edit=_last_t_huge), "--dynamic"],
        ["rec.csv", "data row 29", "column 't'", "86400"],
    ),
    (
        "header_cell_of_50000_characters",
        lambda w: ["simulate", w.recording(edit=_long_header_cell(50_000))],
        ["rec.csv", "header, col 1", "unknown column 'xxx"],
    ),
    (
        "header_row_beyond_64_kib",
        lambda w: ["simulate", w.recording(edit=_long_header_cell(100_000))],
        ["rec.csv", "line 1", "MAX_HEADER_BYTES"],
    ),
    # an output never replaces an input of the same command (nothing is run, nothing written)
    (
        "out_is_the_input_csv",
        lambda w: ["simulate", w.recording(give="csv"), "--out", "rec.csv"],
        ["--out rec.csv", "would replace the input", "rec.csv"],
    ),
    (
        "out_is_the_csv_of_a_json_input",
        lambda w: ["simulate", w.recording(), "--out", "./rec.csv"],
        ["--out rec.csv", "would replace the input", "rec.csv"],
    ),
    (
        "json_is_the_sidecar_of_a_csv_input",
        lambda w: ["simulate", w.recording(give="csv"), "--json", "rec.json"],
        ["--json rec.json", "would replace the input", "rec.json"],
    ),
    (
        "json_is_the_params_file",
        lambda w: [
            "simulate",
            REC,
            "--params",
            w.params({"p": {"kL": 2e7}}),
            "--json",
            "params.json",
        ],
        ["--json params.json", "would replace the input", "params.json"],
    ),
    (
        "out_is_a_symlink_to_the_input",
        lambda w: ["simulate", w.recording(), "--out", w.link("l.csv", "rec.csv")],
        ["--out", "l.csv", "would replace the input", "rec.csv"],
    ),
    (
        "json_is_a_hard_link_to_the_sidecar",
        lambda w: [
            "simulate",
            w.recording(give="csv"),
            "--json",
            w.link("h.json", w.folder / "rec.json", hard=True),
        ],
        ["--json", "h.json", "would replace the input", "rec.json"],
    ),
]


@pytest.mark.parametrize(
    ("build", "expected"), [c[1:] for c in BAD_INPUT], ids=[c[0] for c in BAD_INPUT]
)
def test_bad_input_exits_2_with_one_line(tmp_path, build, expected):
    args = build(Inputs(tmp_path))
    proc = run_cli(*args, cwd=tmp_path)
    err = proc.stderr.strip()
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    assert "Traceback" not in proc.stderr
    assert len(err.splitlines()) == 1, err
    assert len(err) <= MAX_MESSAGE, len(err)  # cut to a readable length
    assert err.startswith("ladder-fast")
    for part in expected:
        assert part in err, f"{part!r} not in {err!r}"
    assert proc.stdout == ""


def test_help_explains_with_an_example(tmp_path):
    proc = run_cli("simulate", "--help", cwd=tmp_path)
    assert proc.returncode == 0
    for part in ("examples:", "--pose", "--static", "--dynamic", "--params", "--json", "Default"):
        assert part in proc.stdout
    top = run_cli("--help", cwd=tmp_path)
    assert top.returncode == 0 and "simulate" in top.stdout and "Exit codes" in top.stdout
    version = run_cli("--version", cwd=tmp_path)
    assert version.returncode == 0 and version.stdout.startswith("ladder-fast ")


def test_internal_error_exits_1_with_one_line(tmp_path, monkeypatch, capsys):
    def broken(*args, **kwargs):
        raise RuntimeError("solver exploded")

    # A bug after the (real) simulation: the CSV writer fails.
    monkeypatch.setattr(replay, "write_outputs_csv", broken)
    code = cli.main(["simulate", REC, "--out", str(tmp_path / "o.csv")])
    err = capsys.readouterr().err.strip()
    assert code == 1
    assert len(err.splitlines()) == 1 and "internal error" in err and "solver exploded" in err


def test_parse_pose_converts_degrees():
    theta, alpha, length, payload = framework.parse_pose("90, 45, 28, 180")
    assert (theta, alpha, length, payload) == pytest.approx((np.pi / 2, np.pi / 4, 28.0, 180.0))


def test_negative_pose_value_needs_no_equals_sign():
    assert framework.join_negative_values(["--pose", "-90,45,20,0", "x"]) == [
        "--pose=-90,45,20,0",
        "x",
    ]
    assert framework.join_negative_values(["--seed", "3"]) == ["--seed", "3"]


def test_params_file_forms(tmp_path):
    w = Inputs(tmp_path)
    assert framework.load_params_file(w.params({"p": {"kL": 2e7, "kWF": 4e6}, "cost": 3})) == {
        "kL": 2e7,
        "kWF": 4e6,
    }
    assert framework.load_params_file(w.params({"kT1": 3e7})) == {"kT1": 3e7}
    full = framework.load_params_file(w.params({"p": list(range(1, 11))}))
    assert list(full) == list(framework.PARAM_NAMES) and full["kWF"] == 10.0


# ---------------------------------------------------------------------------------------------
# simulate end to end, on the real core


def _simulate(tmp_path: Path, *args: str) -> tuple[int, dict, str, str]:
    out_json = tmp_path / "result.json"
    code = cli.main(["simulate", *args, "--json", str(out_json), "--quiet"])
    result = json.loads(out_json.read_text()) if out_json.exists() else {}
    return code, result, "", ""


def test_simulate_static_recording(tmp_path, capsys):
    out_csv = tmp_path / "sim.csv"
    code, result, _, _ = _simulate(tmp_path, REC, "--out", str(out_csv))
    stdout = capsys.readouterr().out
    assert code == 0
    for key in ("command", "version", "vehicle", "wall_s", "outputs_csv", "events", "mode"):
        assert key in result
    assert result["command"] == "simulate" and result["vehicle"] == "alpha"
    assert result["mode"] == "static" and result["recording"] == REC
    assert result["wall_s"] >= 0
    assert set(result["rms_residual"]) == set(result["noise"]) == set(SENSOR_CHANNELS)
    assert result["noise"]["FO_RR"] == pytest.approx(34.669, abs=1e-3)
    # The sweep unloads outriggers as the ladder swings: events from the contact flags.
    kinds = {(e["outrigger"], e["kind"]) for e in result["events"]}
    assert ("RR", "liftoff") in kinds and ("RR", "touchdown") in kinds
    assert ("FL", "liftoff") in kinds and ("FR", "liftoff") in kinds
    for e in result["events"]:
        assert set(e) == {"t", "outrigger", "kind"}
    lines = out_csv.read_text().splitlines()
    assert lines[0] == ",".join(("t",) + SENSOR_CHANNELS)
    assert len(lines) == 1 + len(read_recording(bundled_recording(REC)))
    assert "rms residual" in stdout and "outputs:" in stdout
    # Physics: the static replay with nominal stiffness is within a few noise levels.
    for key in SENSOR_CHANNELS:
        assert result["rms_residual"][key] < 40 * result["noise"][key], key


def test_simulate_default_mode_is_dynamic_for_impulse(tmp_path, capsys):
    code, result, _, _ = _simulate(tmp_path, "alpha_impulse_mode", "--out", str(tmp_path / "o.csv"))
    assert code == 0 and result["mode"] == "dynamic"
    for e in result["events"]:
        assert set(e) == {"t", "outrigger", "kind"} and 0 <= e["t"] <= 20.0
    code, result, _, _ = _simulate(
        tmp_path, "alpha_impulse_mode", "--static", "--out", str(tmp_path / "o.csv")
    )
    assert result["mode"] == "static"


def test_simulate_json_to_stdout_keeps_stdout_clean(tmp_path, capsys):
    code = cli.main(["simulate", REC, "--json", "-", "--out", str(tmp_path / "o.csv")])
    captured = capsys.readouterr()
    assert code == 0
    result = json.loads(captured.out)  # nothing but the JSON object on stdout
    assert result["command"] == "simulate"
    assert "rms residual" in captured.err  # the human summary moved to stderr


def test_simulate_params_and_plots(tmp_path, capsys):
    params = Inputs(tmp_path).params({"p": {"kT1": 6.4e7}})
    code, result, _, _ = _simulate(
        tmp_path, REC, "--params", params, "--plots", str(tmp_path / "figs"),
        "--out", str(tmp_path / "o.csv"),
    )  # fmt: skip
    assert code == 0
    assert result["params"]["kT1"] == 6.4e7 and result["params"]["kL"] == 2.0e7
    assert len(result["plots"]) == 4
    for path in result["plots"]:
        assert Path(path).stat().st_size > 1000 and path.endswith(".png")


def test_simulate_pose(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, result, _, _ = _simulate(tmp_path, "--vehicle", "alpha", "--pose", "90,45,28,180")
    assert code == 0 and result["mode"] == "static" and result["rows"] == 1
    assert result["rms_residual"] is None and result["noise"] is None
    # No CSV unless --out names one: never into the current folder unasked.
    assert result["outputs_csv"] is None and list(tmp_path.iterdir()) == [tmp_path / "result.json"]
    code, result, _, _ = _simulate(
        tmp_path, "--vehicle", str(bundled_vehicle("alpha")), "--pose", "-90,45,28,180",
        "--dynamic", "--duration", "1", "--dt", "0.1",
    )  # fmt: skip
    assert code == 0 and result["mode"] == "dynamic" and result["rows"] == 11


def test_simulate_residual_is_at_the_noise_level(tmp_path, capsys):
    """Synthesise a recording from the simulator's own outputs: the residual is the sensor noise."""
    from ladder_fast.model import sim

    rec = read_recording(bundled_recording(REC))
    vehicle = sim.load_vehicle(bundled_vehicle("alpha"))
    y = sim.simulate_static(vehicle, rec.pose).y
    sensors = rec.sensors.with_vehicle_noise(vehicle.sensors)
    synth = synthesize_recording("synth", rec.t, rec.pose, y, sensors, scale_phase=0.2, rng=11)
    path, _ = write_recording(synth, tmp_path / "synth.csv.gz")
    code, result, _, _ = _simulate(tmp_path, str(path), "--out", str(tmp_path / "o.csv"))
    assert code == 0
    noise = noise_by_channel(sensors)
    for key in SENSOR_CHANNELS:
        assert result["noise"][key] == pytest.approx(noise[key])
        ratio = result["rms_residual"][key] / noise[key]
        assert 0.5 < ratio < 1.3, (key, ratio)


# ---------------------------------------------------------------------------------------------
# With the real simulator


@pytest.mark.parametrize("mode", ["--static", "--dynamic"])
def test_replay_clean_sweep_with_true_stiffness_is_within_noise(tmp_path, shared_dir, keys, mode):
    truth = dict(zip(framework.PARAM_NAMES, keys["alpha_sweep_clean"]["p_true"], strict=True))
    params = Inputs(tmp_path).params({"p": truth})
    rec = shared_dir / "recordings" / "alpha_sweep_clean.json"
    proc = run_cli(
        "simulate", str(rec), mode, "--params", params, "--json", "r.json", "--out", "o.csv",
        "--quiet", cwd=tmp_path,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    result = json.loads((tmp_path / "r.json").read_text())
    for key in SENSOR_CHANNELS:
        ratio = result["rms_residual"][key] / result["noise"][key]
        assert ratio < 1.5, (key, ratio, result["rms_residual"][key])


_PROGRESS_DEMO = """
import argparse, sys, time
import numpy as np
from ladder_fast.cli.framework import Context
ctx = Context("demo", argparse.Namespace(quiet=QUIET), np.random.default_rng(), 1, sys.stdout, 0.0)
with ctx.progress(total=2, desc="demo", unit="step") as bar:
    bar.stage("waiting")
    time.sleep(1.6)  # one long blocking step, like a call into the core
    bar.update(2)
"""


@pytest.mark.skipif(sys.platform == "win32", reason="needs a pseudo-terminal")
@pytest.mark.parametrize("quiet", [False, True])
def test_progress_bar_only_on_a_terminal_and_not_quiet(tmp_path, quiet):
    import fcntl
    import pty
    import struct
    import termios

    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
    env = dict(os.environ, PYTHONPATH=str(PACKAGE_PARENT))
    code = _PROGRESS_DEMO.replace("QUIET", str(quiet))
    proc = subprocess.Popen([sys.executable, "-c", code], stderr=slave, env=env, cwd=tmp_path)
    os.close(slave)
    out = b""
    while True:
        try:
            chunk = os.read(master, 4096)
        except OSError:
            break
        if not chunk:
            break
        out += chunk
    assert proc.wait(timeout=60) == 0
    os.close(master)
    shown = "demo:" in out.decode(errors="replace")
    assert shown == (not quiet), out


def test_scheduler_without_dask_is_bad_input(monkeypatch, capsys):
    """Without dask installed, --scheduler is exit 2 naming what to install."""
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed -> ImportError
    code = cli.main(
        ["montecarlo", "--vehicle", "alpha", "--samples", "10", "--theta-deg", "120",
         "--scheduler", "tcp://127.0.0.1:9"]
    )  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1
    assert "--scheduler tcp://127.0.0.1:9" in err and "pip install 'dask[distributed]'" in err

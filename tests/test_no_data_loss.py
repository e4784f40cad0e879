"""Nothing lost: atomic writes, no output over an input, the JSON before stdout (closed pipes),
and no file in the current folder unasked."""

from __future__ import annotations

import errno
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import ladder_fast
import ladder_fast.cli as cli
import ladder_fast.io.io_safe as io_safe
import pytest
from ladder_fast.errors import InputError
from ladder_fast.io.io_safe import atomic_path, atomic_write, guard_inputs, read_json, save_figure
from test_cli_input import Inputs, run_cli

PACKAGE = Path(ladder_fast.__file__).resolve().parent
POSE = ["simulate", "--vehicle", "alpha", "--pose", "90,45,28,180", "--quiet"]


# ---------------------------------------------------------------------------------------------
# Atomic writes


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if ".tmp-" in p.name)


def test_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "result.json"
    target.write_text('{"good": true}\n')
    with pytest.raises(InputError, match=r"--json .*result\.json: cannot write \(No space left"):
        with atomic_path(target, "--json") as tmp:
            tmp.write_text('{"trunc')  # half written, then the disk is full
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    assert target.read_text() == '{"good": true}\n'
    assert _leftovers(tmp_path) == []
    with pytest.raises(KeyboardInterrupt), atomic_path(target) as tmp:
        tmp.write_text("partial")
        raise KeyboardInterrupt
    assert target.read_text() == '{"good": true}\n' and _leftovers(tmp_path) == []


def test_cli_json_on_a_full_disk_keeps_the_previous_json(tmp_path, monkeypatch, capsys):
    """The issue's case: a full disk left a truncated JSON in place of a good one."""
    target = tmp_path / "r.json"
    target.write_text('{"previous": "result"}\n')

    def full_disk(src, dst):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(io_safe.os, "replace", full_disk)
    code = cli.main([*POSE, "--json", str(target)])
    err = capsys.readouterr()
    assert code == 2 and "No space left on device" in err.err and "--json" in err.err
    assert err.out == ""  # no summary for a command that did not complete
    assert target.read_text() == '{"previous": "result"}\n' and _leftovers(tmp_path) == []


def test_atomic_write_keeps_mode_and_content(tmp_path):
    p = atomic_write(tmp_path / "a.csv", "t,x\n1,2\n")
    assert p.read_text() == "t,x\n1,2\n"
    umask = os.umask(0)
    os.umask(umask)
    assert p.stat().st_mode & 0o777 == 0o666 & ~umask  # as open() would make it, not 0600


def test_save_figure_writes_a_png_atomically(tmp_path):
    from matplotlib.figure import Figure

    fig = Figure()
    fig.add_subplot().plot([0, 1], [1, 0])
    path = save_figure(fig, tmp_path / "f.png", dpi=50)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and _leftovers(tmp_path) == []


_WRITERS = re.compile(
    r"\.savefig\(|\.write_text\(|\.write_bytes\(|json\.dump\(|np\.save|savemat\(|"
    r"open\([^)]*['\"][wax]b?['\"]|Path\.cwd\(|os\.getcwd\("
)


def test_every_file_is_written_through_io_safe():
    """No module but io_safe writes a file itself (so every write is atomic and checked against
    the inputs), and none looks at the current folder."""
    offenders = []
    for path in sorted(PACKAGE.rglob("*.py")):
        if path.name == "io_safe.py":
            continue
        for n, line in enumerate(path.read_text().splitlines(), 1):
            code = line.split("#", 1)[0]
            if _WRITERS.search(code) and "save_figure(" not in code:
                offenders.append(f"{path.relative_to(PACKAGE)}:{n}: {line.strip()}")
    assert offenders == []


# ---------------------------------------------------------------------------------------------
# An output never replaces an input


def test_atomic_write_refuses_a_registered_input(tmp_path):
    inp = tmp_path / "rec.csv"
    inp.write_text("measured\n")
    os.symlink(inp, tmp_path / "link.csv")
    with guard_inputs([inp]):
        for out in (inp, tmp_path / "link.csv", tmp_path / "sub" / ".." / "rec.csv"):
            with pytest.raises(InputError, match="would replace the input"):
                atomic_write(out, "simulated\n", "--out")
        atomic_write(tmp_path / "other.csv", "simulated\n")
    atomic_write(tmp_path / "link.csv", "after\n")  # outside the command: allowed again
    assert (tmp_path / "other.csv").exists()


@pytest.mark.parametrize(
    ("given", "option", "target"),
    [
        ("csv", "--out", "rec.csv"),
        ("json", "--out", "rec.csv"),
        ("csv", "--json", "rec.json"),
        ("json", "--json", "rec.json"),
        ("csv", "--out", "rec.json"),
    ],
)
def test_refused_outputs_leave_the_recording_byte_for_byte(tmp_path, given, option, target):
    w = Inputs(tmp_path)
    arg = w.recording(give=given)
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    proc = run_cli("simulate", arg, option, target, "--quiet", cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert "would replace the input" in proc.stderr and target in proc.stderr
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before


def test_plots_cannot_replace_an_input(tmp_path, capsys):
    """A figure is an output too: a --params file named like a figure stays as it was."""
    figs = tmp_path / "figs"
    assert cli.main([*POSE, "--plots", str(figs)]) == 0
    fake = sorted(figs.iterdir())[0]  # a name simulate gives a figure
    fake.write_text('{"p": {"kL": 2e7}}')
    code = cli.main([*POSE, "--params", str(fake), "--plots", str(figs)])
    err = capsys.readouterr().err
    assert code == 2 and "would replace the input" in err, err
    assert fake.read_text() == '{"p": {"kL": 2e7}}'


# ---------------------------------------------------------------------------------------------
# The JSON before stdout; a closed stdout


def _env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(
        p for p in (str(PACKAGE.parent), env.get("PYTHONPATH")) if p
    )
    env.pop("LADDER_FAST_DEBUG", None)
    return env


def test_closed_stdout_still_writes_the_json_and_exits_0(tmp_path):
    """stdout a pipe whose reader is gone before anything is written (the worst case of
    `| head -1`): the JSON is complete, nothing on stderr, exit 0 (documented in --help)."""
    out = tmp_path / "r.json"
    proc = subprocess.Popen(
        [sys.executable, "-m", "ladder_fast", *POSE, "--json", str(out)],
        cwd=tmp_path,
        env=_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    proc.stdout.close()  # the reader goes away at once
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 0, err
    assert err == ""
    result = json.loads(out.read_text())
    assert result["command"] == "simulate" and result["rows"] == 1


def test_head_minus_one_gets_the_first_line_and_the_json_is_written(tmp_path):
    out = tmp_path / "r.json"
    cmd = " ".join([sys.executable, "-m", "ladder_fast", *POSE, "--json", str(out)])
    proc = subprocess.run(
        ["bash", "-c", f"set -o pipefail; {cmd} | head -1"],
        cwd=tmp_path,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("simulate: pose") and len(proc.stdout.splitlines()) == 1
    assert proc.stderr == ""
    assert json.loads(out.read_text())["command"] == "simulate"


def test_help_documents_the_closed_stdout_exit_code(tmp_path):
    proc = run_cli("--help", cwd=tmp_path)
    assert proc.returncode == 0 and "head -1" in proc.stdout and "exit code stays 0" in proc.stdout


# ---------------------------------------------------------------------------------------------
# Outputs beside the input or where named, never into the current folder unasked


@pytest.mark.parametrize(
    "args",
    [
        ["simulate", "alpha_sweep_clean"],
        ["simulate", "alpha_impulse_mode", "--static"],
        ["simulate", "--vehicle", "alpha", "--pose", "90,45,28,180"],
        [
            "simulate",
            "--vehicle",
            "alpha",
            "--pose",
            "90,45,28,180",
            "--dynamic",
            "--duration",
            "1",
        ],
        ["identify", "alpha_sweep_clean", "--maxiter", "3"],
        ["sensitivity", "alpha_sweep_clean"],
        ["liftoff", "alpha_liftoff_p120"],
        ["impulse", "alpha_impulse_mode"],
        ["modes", "--vehicle", "alpha"],
        ["montecarlo", "--vehicle", "alpha", "--samples", "20", "--theta-deg", "120"],
    ],
    ids=lambda a: "_".join(x.strip("-") for x in a[:3]),
)
def test_no_command_writes_into_the_current_folder_unasked(tmp_path, args):
    proc = run_cli(*args, "--quiet", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip()
    assert sorted(os.listdir(tmp_path)) == []


def test_simulate_writes_beside_the_recording_or_into_the_folder_given(tmp_path):
    data, cwd = tmp_path / "runs", tmp_path / "cwd"
    data.mkdir()
    cwd.mkdir()
    rec = Inputs(data).recording(name="sweep")
    proc = run_cli("simulate", rec, "--quiet", "--json", "-", cwd=cwd)
    assert proc.returncode == 0, proc.stderr
    beside = data / "sweep_simulated.csv"
    assert json.loads(proc.stdout)["outputs_csv"] == str(beside)
    assert beside.read_text().startswith("t,FO_RR,") and os.listdir(cwd) == []
    (cwd / "out").mkdir()
    proc = run_cli("simulate", rec, "--quiet", "--out", "out", "--json", "-", cwd=cwd)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["outputs_csv"] == str(Path("out") / "sweep_simulated.csv")
    assert os.listdir(cwd / "out") == ["sweep_simulated.csv"]
    proc = run_cli("simulate", "alpha_sweep_clean", "--quiet", "--out", "new/", cwd=cwd)
    assert proc.returncode == 0, proc.stderr
    assert os.listdir(cwd / "new") == ["alpha_sweep_clean_simulated.csv"]


# ---------------------------------------------------------------------------------------------
# Bounded JSON input


def test_read_json_limits(tmp_path, monkeypatch):
    p = tmp_path / "x.json"
    p.write_text('{"a": ' + "9" * 400 + ', "b": -' + "9" * 400 + ', "c": 12}')
    obj = read_json(p)
    assert obj["a"] == float("inf") and obj["b"] == float("-inf") and obj["c"] == 12
    assert isinstance(obj["c"], int)
    p.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(InputError, match="nested too deeply"):
        read_json(p, "--spread")
    monkeypatch.setattr(io_safe, "MAX_JSON_BYTES", 10)
    p.write_text('{"a": 1.0, "b": 2.0}')
    with pytest.raises(InputError, match=r"x\.json: 20 bytes, more than the 10 bytes"):
        read_json(p)

"""The commands README.md shows work as written: every `ladder-fast ...` line of its shell
blocks runs on the bundled data (in a scratch folder, progress bars off) and exits 0, writing
what it says; the diagnose example's verdict and finding are the ones the README prints."""

from __future__ import annotations

import json
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


def readme_commands() -> list[str]:
    """The `ladder-fast` lines of README.md's ```sh blocks, comments stripped."""
    text = README.read_text()
    cmds = []
    for block in re.findall(r"```sh\n(.*?)```", text, flags=re.S):
        for line in block.splitlines():
            line = line.split("#", 1)[0].strip()
            if line.startswith("ladder-fast ") and "COMMAND" not in line:
                cmds.append(line)
    return cmds


def test_readme_has_the_commands():
    cmds = readme_commands()
    names = {c.split()[1] for c in cmds}
    assert {"identify", "diagnose", "simulate", "liftoff", "montecarlo"} <= names, names


@pytest.mark.parametrize("cmd", readme_commands())
def test_readme_command_runs(cmd, tmp_path):
    args = shlex.split(cmd)[1:]
    if "--quiet" not in args:
        args.append("--quiet")
    proc = subprocess.run(
        [sys.executable, "-m", "ladder_fast", *args],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, (cmd, proc.stderr[-2000:])
    assert proc.stdout.strip(), cmd
    if "--plots" in args:
        folder = tmp_path / args[args.index("--plots") + 1]
        assert list(folder.glob("*.png")), f"{cmd}: no figures in {folder}"
    if "--json" in args:
        out = json.loads((tmp_path / args[args.index("--json") + 1]).read_text())
        if args[0] == "diagnose":
            assert out["verdict"] == "explained"
            top = out["findings"][0]
            assert (top["effect"], top["location"]) == ("setup_offset", "FL")
            assert abs(top["params"]["value"] + 0.004) < 0.0008

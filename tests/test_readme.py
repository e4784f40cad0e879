"""README.md's first steps work as written and print what it says: every `ladder-fast ...` line
of its shell blocks runs, in order, in one scratch folder (identify writes params.json, the
commands after it read it), exits 0 and writes what it says; and every figure the README quotes
from these commands (the list under the first steps, the diagnose output) agrees with what the
commands print now, to the last digit the README shows."""

from __future__ import annotations

import json
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest
from ladder_fast.plots.figure import closes_circle

README = Path(__file__).resolve().parents[1] / "README.md"


def readme_commands() -> list[str]:
    """The `ladder-fast` lines of README.md's ```sh blocks, in order, comments stripped."""
    text = README.read_text()
    cmds = []
    for block in re.findall(r"```sh\n(.*?)```", text, flags=re.S):
        for line in block.splitlines():
            line = line.split("#", 1)[0].strip()
            if line.startswith("ladder-fast ") and "COMMAND" not in line:
                cmds.append(line)
    return cmds


# The README's text with its line breaks folded, so that a quoted sentence can span lines.
TEXT = " ".join(README.read_text().split())


def stated(pattern: str) -> tuple[str, ...]:
    """The figures the README states where `pattern` (a regex with groups) matches."""
    m = re.search(pattern, TEXT)
    assert m, f"README.md no longer says: {pattern}"
    return m.groups()


def agrees(text: str, value: float) -> bool:
    """The value, as printed to the README's digits, is the README's figure (one unit of the
    last digit of slack: a figure on the rounding edge may print either way)."""
    decimals = len(text.split(".")[1]) if "." in text else 0
    return abs(value - float(text)) <= 10.0**-decimals * 1.0001


def run(folder: Path, args: list[str], json_name: str) -> dict:
    """Run `ladder-fast ARGS --quiet` in folder (with --json json_name unless given)."""
    args = list(args)
    if "--quiet" not in args:
        args.append("--quiet")
    if "--json" not in args and "--help" not in args:
        args += ["--json", json_name]
    proc = subprocess.run(
        [sys.executable, "-m", "ladder_fast", *args],
        cwd=folder,
        capture_output=True,
        text=True,
        timeout=900,
    )
    out = None
    if proc.returncode == 0:
        out = json.loads((folder / args[args.index("--json") + 1]).read_text())
    return {"args": args, "proc": proc, "json": out}


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, dict]:
    """Every README command, run in README order in one folder: {command line: run}."""
    folder = tmp_path_factory.mktemp("readme")
    results = {}
    for k, cmd in enumerate(readme_commands()):
        results[cmd] = run(folder, shlex.split(cmd)[1:], f"readme_{k}.json")
        results[cmd]["folder"] = folder
    return results


def output_of(runs: dict, prefix: str) -> dict:
    """The JSON of the README command that starts with `ladder-fast PREFIX`."""
    hits = [r for cmd, r in runs.items() if cmd.startswith(f"ladder-fast {prefix}")]
    assert len(hits) == 1, f"README.md: {len(hits)} commands start with {prefix!r}"
    proc = hits[0]["proc"]
    assert proc.returncode == 0, (prefix, proc.stderr[-2000:])
    return hits[0]["json"]


def runs_stdout(runs: dict, prefix: str) -> str:
    """What the README command that starts with `ladder-fast PREFIX` printed."""
    (r,) = [r for cmd, r in runs.items() if cmd.startswith(f"ladder-fast {prefix}")]
    return r["proc"].stdout


def test_readme_chain_identify_then_params():
    """The first command identifies and writes params.json; every later one that takes a
    stiffness reads it (a command on the nominal stiffness would not print the README's
    figures: that was issue 10)."""
    cmds = readme_commands()
    names = [c.split()[1] for c in cmds]
    assert {"identify", "diagnose", "simulate", "liftoff", "montecarlo", "impulse"} <= set(names)
    assert names[0] == "identify" and "--json params.json" in cmds[0]
    for cmd in cmds[1:]:
        assert "--params params.json" in cmd, cmd


@pytest.mark.parametrize("cmd", readme_commands())
def test_readme_command_runs(cmd, runs):
    r = runs[cmd]
    proc = r["proc"]
    assert proc.returncode == 0, (cmd, proc.stderr[-2000:])
    assert proc.stdout.strip(), cmd
    args = r["args"]
    if "--plots" in args:
        folder = r["folder"] / args[args.index("--plots") + 1]
        written = [Path(p).name for p in r["json"]["plots"]]
        assert written and all((folder / name).stat().st_size > 10_000 for name in written), cmd


def test_identify_figure(runs):
    (chi2,) = stated(r"reduced chi\^2 of the samples ([\d.]+)")
    out = output_of(runs, "identify")
    assert agrees(chi2, out["chi2_reduced"]), (chi2, out["chi2_reduced"])


def test_simulate_figures(runs):
    lo, hi = stated(r"`simulate alpha_sweep_clean`: RMS residual ([\d.]+)-([\d.]+) times")
    out = output_of(runs, "simulate alpha_sweep_clean")
    ratios = [out["rms_residual"][k] / out["noise"][k] for k in out["noise"]]
    assert agrees(lo, min(ratios)) and agrees(hi, max(ratios)), (lo, hi, min(ratios), max(ratios))
    (fo_rr,) = stated(r"`simulate --pose`: the rear-left outrigger lifted off \(FO_RL 0 N\), "
                      r"FO_RR ([\d.]+) kN")  # fmt: skip
    output_of(runs, "simulate --vehicle alpha --pose")  # ran
    printed = runs_stdout(runs, "simulate --vehicle alpha --pose")
    assert re.search(r"^FO_RL\s+0\.0 N", printed, flags=re.M), printed
    m = re.search(r"^FO_RR\s+([\d.]+) N", printed, flags=re.M)
    assert m and agrees(fo_rr, float(m[1]) / 1e3), (fo_rr, printed)


def test_sensitivity_figures(runs):
    weakest, next_up = stated(
        r"kG the weakest-determined parameter \(FIM eigenvalue ([\d.]+) against ([\d.]+) for "
        r"the next\), kL the strongest"
    )
    out = output_of(runs, "sensitivity")
    assert out["eigen_parameter"][0] == "kL" and out["eigen_parameter"][-1] == "kG"
    assert agrees(weakest, out["eigenvalues"][-1]) and agrees(next_up, out["eigenvalues"][-2])


def test_liftoff_figures(runs):
    m_sim, m_meas, err = stated(
        r"`liftoff`: critical moment ([\d.]+) kN m simulated against ([\d.]+) kN m measured, "
        r"error ([+-][\d.]+) %"
    )
    (row,) = output_of(runs, "liftoff")["rows"]
    assert agrees(m_sim, row["M_crit_sim"] / 1e3) and agrees(m_meas, row["M_crit_meas"] / 1e3)
    assert agrees(err, 100 * row["err_rel"]), (err, 100 * row["err_rel"])


def test_nominal_stiffness_figure(runs):
    """The README's warning: the same lift-off ramp without --params misses by what it says."""
    nominal, identified = stated(
        r"prints a critical-moment error of ([+-][\d.]+) % instead of ([+-][\d.]+) %"
    )
    folder = next(iter(runs.values()))["folder"]
    r = run(folder, ["liftoff", "alpha_liftoff_p120"], "nominal_liftoff.json")
    assert r["proc"].returncode == 0, r["proc"].stderr[-2000:]
    (row,) = r["json"]["rows"]
    assert agrees(nominal, 100 * row["err_rel"]), (nominal, 100 * row["err_rel"])
    (row,) = output_of(runs, "liftoff")["rows"]
    assert agrees(identified, 100 * row["err_rel"])


def test_montecarlo_figures(runs):
    theta, nominal, median, q05, q95 = stated(
        r"shortest at (\d+) deg, ([\d.]+) m; the Monte Carlo median there ([\d.]+) m "
        r"\(5-95 %: ([\d.]+)-([\d.]+) m\)"
    )
    rows = output_of(runs, "montecarlo")["per_theta"]
    short = min(rows, key=lambda r: r["L_crit_nominal"])
    assert short["theta_deg"] == float(theta)
    q = short["L_crit_quantiles"]
    assert agrees(nominal, short["L_crit_nominal"]) and agrees(median, q["0.5"])
    assert agrees(q05, q["0.05"]) and agrees(q95, q["0.95"])
    stated(r"The polar figure is closed over the circle")
    assert closes_circle([r["theta_deg"] for r in rows])


def test_impulse_figures(runs):
    offset, ampl = stated(r"phi1 steady offset ([+-][\d.]+) %, largest amplitude ([+-][\d.]+) %")
    out = output_of(runs, "impulse")
    assert out["with_mode"] is True
    assert agrees(offset, out["offset_err_pct"]["phi1"]), out["offset_err_pct"]["phi1"]
    assert agrees(ampl, out["amplitude_err_pct"]["phi1"]), out["amplitude_err_pct"]["phi1"]


def test_modes_figures(runs):
    lowest, ratio, ladder = stated(
        r"lowest chassis mode ([\d.]+) Hz, ([\d.]+) times the ladder's ([\d.]+) Hz"
    )
    out = output_of(runs, "modes")
    assert agrees(lowest, out["modes"][0]["freq_hz"]) and agrees(ladder, out["ladder_freq_hz"])
    assert agrees(ratio, out["ratio_lowest_chassis_to_ladder"])


def test_diagnose_output_block(runs):
    verdict, effect, where, value = stated(
        r"verdict: (\w+): .*? findings .*? (\w+) at (\w+): value = ([+-]?[\d.]+)"
    )
    out = output_of(runs, "diagnose")
    top = out["findings"][0]
    assert out["verdict"] == verdict and (top["effect"], top["location"]) == (effect, where)
    assert agrees(value, top["params"]["value"]), (value, top["params"]["value"])
    before, after = stated(r"over \d+ readings \(chi\^2/dof ([\d.]+) -> ([\d.]+)\)")
    assert agrees(before, out["fit"]["before"]["chi2_reduced"])
    assert agrees(after, out["fit"]["after"]["chi2_reduced"])
    m_meas, m_nom, err_nom, m_ext, err_ext = stated(
        r"M_crit measured ([\d.]+) kN m, nominal model ([\d.]+) kN m \(error ([+-][\d.]+) %\), "
        r"extended model ([\d.]+) kN m \(error ([+-][\d.]+) %\)"
    )
    (row,) = out["liftoff"]
    assert agrees(m_meas, row["M_crit_meas"] / 1e3) and agrees(m_nom, row["M_crit_before"] / 1e3)
    assert agrees(m_ext, row["M_crit_after"] / 1e3)
    assert agrees(err_nom, 100 * row["err_rel_before"]), (err_nom, row["err_rel_before"])
    assert agrees(err_ext, 100 * row["err_rel_after"]), (err_ext, row["err_rel_after"])

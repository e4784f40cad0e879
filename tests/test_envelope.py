"""The dynamic outreach limit (`ladder_fast.envelope`, `ladder-fast envelope`): a slow maneuver
gives the static limit, a full-rate stop a shorter one that dynamic runs 0.1 m either side
confirm; statuses; the maneuver table's bad input; the CLI's JSON."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from ladder_fast import cli
from ladder_fast.dynamics.envelope import (
    BELOW_RANGE,
    LIMIT,
    NO_LIMIT,
    dynamic_envelope,
    run_maneuver,
)
from ladder_fast.dynamics.maneuvers import (
    MANEUVERS,
    ManeuverError,
    get_maneuver,
    read_maneuver_table,
)
from ladder_fast.model import sim


@pytest.fixture(scope="module")
def vehicle(shared_dir: Path) -> sim.Vehicle:
    return sim.load_vehicle(shared_dir / "vehicles" / "alpha.toml")


def _table(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def slow_table(tmp_path_factory) -> Path:
    # 0.05 deg/s (1/60 of the drive's maximum) for 10 s: quasi-static
    d = tmp_path_factory.mktemp("maneuver")
    return _table(d / "slow.csv", "t,elevation_rate\n0,0.05\n10,0\n")


def test_slow_maneuver_gives_the_static_limit(vehicle, slow_table):
    env = dynamic_envelope(vehicle, [90.0, 180.0], read_maneuver_table(slow_table, vehicle))
    for r in env.rows:
        assert r.static_status == LIMIT and r.dynamic_status == LIMIT
        assert r.L_crit_dynamic <= r.L_crit_static
        # measured: 0.28 % (90 deg) and 0.29 % (180 deg), the drive's start still shows
        assert r.L_crit_dynamic == pytest.approx(r.L_crit_static, rel=5e-3)


# the elevation maneuvers (the slew ones: tests/test_slewing.py)
@pytest.mark.parametrize("name", sorted(n for n in MANEUVERS if n.startswith("elevation")))
def test_full_rate_stop_is_shorter_and_confirmed_either_side(vehicle, name):
    m = get_maneuver(name, vehicle)
    env = dynamic_envelope(vehicle, [120.0], m, tol=0.02)
    (r,) = env.rows
    assert r.static_status == LIMIT and r.dynamic_status == LIMIT
    # measured at 120 deg: 26.52 m static, 22.07 m (start_stop, -16.8 %), 22.94 m (-13.5 %)
    assert r.L_crit_dynamic < 0.9 * r.L_crit_static
    assert r.outrigger == "FL"  # the front outrigger opposite the ladder
    theta = math.radians(r.theta_deg)
    alpha = math.radians(45.0)
    below = run_maneuver(vehicle, m, theta, alpha, r.L_crit_dynamic - 0.1)
    above = run_maneuver(vehicle, m, theta, alpha, r.L_crit_dynamic + 0.1)
    at = run_maneuver(vehicle, m, theta, alpha, r.L_crit_dynamic)
    assert not below.lifts and below.min_force > 0
    assert above.lifts and above.outrigger == "FL"
    # the margin is the least force of the run at the limit, and small: within the bracket
    assert r.min_force_margin == pytest.approx(at.min_force, abs=1e-6)
    assert 0 < r.min_force_margin < below.min_force
    # ... and statically that length holds with much to spare
    static = sim.simulate_static(vehicle, [[theta, alpha, r.L_crit_dynamic, 0.0]])
    assert static.y[0, 3] > 10 * below.min_force


def test_no_limit_in_range_and_a_dynamic_limit_beyond_the_static_range(vehicle, slow_table):
    # at 70 deg elevation no length of the range lifts statically; slowly neither ...
    slow = dynamic_envelope(
        vehicle, [90.0], read_maneuver_table(slow_table, vehicle), alpha_deg=70.0
    )
    (r,) = slow.rows
    assert (r.static_status, r.dynamic_status) == (NO_LIMIT, NO_LIMIT)
    assert r.L_crit_static is None and r.L_crit_dynamic is None and r.loss_pct is None
    assert r.min_force_margin > 0
    # ... but the full-rate start and stop lifts an outrigger below length_max (30.77 m)
    fast = dynamic_envelope(
        vehicle, [90.0], get_maneuver("elevation_start_stop", vehicle), alpha_deg=70.0, tol=0.05
    )
    (r,) = fast.rows
    assert (r.static_status, r.dynamic_status) == (NO_LIMIT, LIMIT)
    assert 25.0 < r.L_crit_dynamic < float(vehicle.ladder["length_max"])


def test_statuses_are_the_documented_ones():
    assert (LIMIT, NO_LIMIT, BELOW_RANGE) == (
        "limit",
        "no limit in range",
        "unloaded at length_min",
    )


def test_named_maneuvers_from_the_vehicle_limits(vehicle):
    rm = float(vehicle.ladder["elevation_rate_max"])
    m = get_maneuver("elevation_start_stop", vehicle)
    np.testing.assert_allclose(m.t, [0.0, 0.5])
    np.testing.assert_allclose(m.rate, [rm, 0.0])
    e = get_maneuver("elevation_emergency_stop", vehicle)
    assert e.rate[0] == rm and e.t[1] >= 5 * float(vehicle.ladder["elevation_time_constant"])
    assert e.to_json()["elevation_rate_deg_s"][0] == pytest.approx(3.0)


# ---------------------------------------------------------------------------------------------
# Bad input: one line on stderr, exit 2, naming what is wrong

BAD_TABLES = [
    # (file text, words the message must contain)
    ("t,rate\n0,1\n", ["row 1", "unknown column 'rate'"]),
    ("t\n0\n", ["row 1", "missing column 'elevation_rate'"]),
    ("elevation_rate,t\n1,0\n", ["row 1", "out of order"]),
    ("t,elevation_rate\n0,1\n2,fast\n", ["row 3", "column 'elevation_rate'", "not a number"]),
    ("t,elevation_rate\n0,1\n0,0\n", ["row 3", "column 't'", "increase strictly"]),
    ("t,elevation_rate\n-1,1\n", ["row 2", "column 't'", "before 0"]),
    (
        "t,elevation_rate\n0,4\n1,0\n",
        ["row 2", "column 'elevation_rate'", "elevation_rate_max_deg"],
    ),
    ("t,elevation_rate\n0,nan\n", ["row 2", "not finite"]),
    ("t,elevation_rate\n0,1,2\n", ["row 2", "3 cells"]),
    ("t,elevation_rate\n", ["no command rows"]),
    ("t,elevation_rate\n0,1\n700,0\n", ["row 3", "spans 700 s", "at most 600 s"]),
    ("", ["empty"]),
]


@pytest.mark.parametrize("text,words", BAD_TABLES)
def test_bad_maneuver_table(vehicle, tmp_path, text, words):
    path = _table(tmp_path / "bad.csv", text)
    with pytest.raises(ManeuverError) as err:
        read_maneuver_table(path, vehicle)
    msg = str(err.value)
    assert str(path) in msg
    for w in words:
        assert w in msg


BAD_OPTIONS = [
    (["--maneuver", "slew_stop"], ["--maneuver 'slew_stop'", "unknown maneuver"]),
    (["--maneuver", "TABLE"], ["bad.csv", "row 1", "unknown column"]),
    (["--maneuver", "missing.csv"], ["missing.csv", "cannot read"]),
    (["--theta-deg", "400"], ["--theta-deg 400", "-360..360"]),
    (["--theta-deg", "a,b"], ["--theta-deg"]),
    (["--alpha-deg", "80"], ["alpha = 80 deg", "elevation_max_deg"]),
    (["--alpha-deg", "74", "--maneuver", "elevation_emergency_stop"], ["above the vehicle's"]),
    (["--payload", "-5"], ["--payload -5"]),
    (["--tol", "0"], ["--tol 0"]),
]


@pytest.mark.parametrize("extra,words", BAD_OPTIONS, ids=lambda x: " ".join(x) if x else "")
def test_cli_bad_input(tmp_path, capsys, extra, words, monkeypatch):
    monkeypatch.chdir(tmp_path)
    _table(tmp_path / "bad.csv", "t,rate\n0,1\n")
    extra = [str(tmp_path / "bad.csv") if x == "TABLE" else x for x in extra]
    args = ["envelope", "--vehicle", "alpha", "--theta-deg", "90", "--quiet", *extra]
    code = cli.main(args)
    out = capsys.readouterr()
    assert code == 2
    assert out.out == ""
    lines = out.err.strip().splitlines()
    assert len(lines) == 1, out.err
    for w in words:
        assert w in lines[0]


def test_cli_json_and_plot(tmp_path, capsys, slow_table):
    out_json = tmp_path / "env.json"
    plot = tmp_path / "env.png"
    code = cli.main(
        [
            "envelope",
            "--vehicle",
            "alpha",
            "--theta-deg",
            "120,90",
            "--maneuver",
            str(slow_table),
            "--json",
            str(out_json),
            "--plot",
            str(plot),
            "--tol",
            "0.05",
            "--quiet",
        ]
    )
    assert code == 0, capsys.readouterr().err
    d = json.loads(out_json.read_text())
    assert {"command", "version", "vehicle", "wall_s", "per_theta", "maneuver"} <= set(d)
    assert d["command"] == "envelope" and d["vehicle"] == "alpha"
    assert [r["theta_deg"] for r in d["per_theta"]] == [120.0, 90.0]
    for r in d["per_theta"]:
        assert {
            "theta_deg",
            "L_crit_static",
            "L_crit_dynamic",
            "outrigger",
            "min_force_margin",
        } <= set(r)
        assert r["L_crit_dynamic"] <= r["L_crit_static"]
        assert r["bracket"][1] - r["bracket"][0] <= 0.05 + 1e-12
    assert d["maneuver"]["name"] == "slow"
    assert d["maneuver"]["elevation_rate_deg_s"] == [0.05, 0.0]
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "margin lost to dynamics" in capsys.readouterr().out


def test_cli_json_never_replaces_the_maneuver_table(tmp_path, capsys, slow_table):
    table = _table(tmp_path / "m.csv", slow_table.read_text())
    code = cli.main(
        ["envelope", "--vehicle", "alpha", "--theta-deg", "90", "--maneuver", str(table),
         "--json", str(table), "--quiet"]
    )  # fmt: skip
    assert code == 2
    assert "would replace the input" in capsys.readouterr().err
    assert table.read_text().startswith("t,elevation_rate")


def test_the_run_is_long_enough(vehicle, monkeypatch):
    # each run ends when the drive has settled and the ladder mode swung two more periods;
    # 30 s more of free oscillation finds no later extreme (measured: 0.6 mm at 120 deg)
    from ladder_fast.dynamics import maneuvers

    m = get_maneuver("elevation_start_stop", vehicle)
    base = dynamic_envelope(vehicle, [120.0], m, tol=0.005).rows[0]
    short = maneuvers.Maneuver.settle_time
    monkeypatch.setattr(
        maneuvers.Maneuver, "settle_time", lambda self, tau, per: short(self, tau, per) + 30.0
    )
    longer = dynamic_envelope(vehicle, [120.0], m, tol=0.005).rows[0]
    assert longer.L_crit_dynamic == pytest.approx(base.L_crit_dynamic, abs=0.005)


def test_unloaded_at_length_min(vehicle):
    # alpha 0 deg, theta 40 deg: statically 12.57 m (0.57 m above length_min), under the
    # full-rate start an outrigger unloads even at length_min; with 150 kg statically too
    m = get_maneuver("elevation_start_stop", vehicle)
    (r,) = dynamic_envelope(vehicle, [40.0], m, alpha_deg=0.0, tol=0.05).rows
    assert (r.static_status, r.dynamic_status) == (LIMIT, BELOW_RANGE)
    assert 12.0 < r.L_crit_static < 13.0 and r.L_crit_dynamic is None
    assert run_maneuver(vehicle, m, math.radians(40.0), 0.0, 12.0).lifts
    (r,) = dynamic_envelope(vehicle, [40.0], m, alpha_deg=0.0, payload=150.0).rows
    assert (r.static_status, r.dynamic_status) == (BELOW_RANGE, BELOW_RANGE)
    assert r.runs == 0 and r.L_crit_static is None

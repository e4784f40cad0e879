"""Critical load: the ramps' Tables 1-2 with identified stiffness, event vs bisection, bad input."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from ladder_fast import _core, cli, names
from ladder_fast.identify import identify
from ladder_fast.io.recording import read_recording
from ladder_fast.liftoff.liftoff import (
    LiftoffRampError,
    compare_liftoff,
    critical_load,
    critical_load_batch,
    first_tipping_angle,
    format_tables,
    measured_critical_load,
)
from ladder_fast.model import sim

RAMPS = ("p120", "n120", "p135", "n135", "p150", "n150")
CLEAN = ("p120", "n120", "p135", "n135")


@pytest.fixture(scope="module")
def vehicle(shared_dir):
    return sim.load_vehicle(shared_dir / "vehicles" / "alpha.toml")


@pytest.fixture(scope="module")
def ramps(shared_dir):
    return {n: read_recording(shared_dir / "recordings" / f"alpha_liftoff_{n}.json") for n in RAMPS}


@pytest.fixture(scope="module")
def p_true(keys):
    """The truth behind the recordings: for the tests that are only about the lift-off search
    and the measurement method, not about the identification."""
    return np.array(keys["alpha_sweep_clean"]["p_true"])


@pytest.fixture(scope="module")
def p_identified(shared_dir, vehicle):
    """The paper's two-run identification of alpha_sweep_clean (seed 0), once per module: the
    stiffness the Tables 1 and 2 are computed with, as in the paper."""
    rec = read_recording(shared_dir / "recordings" / "alpha_sweep_clean.json")
    return identify(rec, vehicle, seed=0).p_vector


def test_tables_with_identified_stiffness(vehicle, ramps, p_identified, keys):
    rows = [compare_liftoff(ramps[n], vehicle, p_identified) for n in RAMPS]
    table = format_tables(rows)
    print("\n" + table)
    by = dict(zip(RAMPS, rows, strict=True))
    for n in RAMPS:
        truth = keys[f"alpha_liftoff_{n}"]["outriggers_lifting"]
        assert truth[by[n].outrigger], f"{n}: measured {by[n].outrigger} lifting"
        assert by[n].simulated.status == "liftoff"
    for n in CLEAN:
        r = by[n]
        assert abs(r.err_rel) < 0.02, f"{n}: moment error {100 * r.err_rel:.2f} %"
        assert abs(r.err_L) < 0.3, f"{n}: length error {r.err_L:.3f} m"
        assert r.simulated.outrigger == r.measured.outrigger
    # The two 150-degree ramps (outriggers not set up again): what the data show. The plate of
    # FL sits 4 mm off (KEYS.json): with the ladder at +150 deg FL is the unloading outrigger and
    # lifts far earlier than the model predicts; at -150 deg FR unloads, the FL offset acts only
    # through the chassis and the error stays small.
    assert by["p150"].err_rel > 0.10
    assert abs(by["n150"].err_rel) < 0.05
    assert by["p150"].err_L > 1.0


def test_measurement_method_against_truth(vehicle, ramps, p_true):
    """With the true stiffness the line fit's zero crossing recovers the model's event: the
    measurement method adds well under 0.5 % on the clean ramps."""
    for n in CLEAN:
        r = compare_liftoff(ramps[n], vehicle, p_true)
        assert abs(r.err_rel) < 0.005, f"{n}: {100 * r.err_rel:.3f} %"
        assert abs(r.err_L) < 0.05
        m = r.measured
        assert m.used.sum() >= 20 and m.slope < 0
        assert abs(r.err_rel * m.M_crit) < 4 * m.M_crit_std + 0.002 * m.M_crit
        # Once unloaded the scale settles at the plate weight (FO = reading - plate ~ 0).
        assert abs(m.floor) <= 2 * m.noise


def test_event_agrees_with_bisection_to_1e6(vehicle, ramps, p_true):
    lo, hi = vehicle.ladder["length_min"], vehicle.ladder["length_max"]
    poses = [(float(np.median(r.theta)), float(np.median(r.alpha)), 270.0) for r in ramps.values()]
    poses += [(math.radians(90), math.radians(30), 180.0), (math.radians(-60), 0.35, 0.0)]
    for theta, alpha, payload in poses:
        ev = critical_load(vehicle, theta, alpha, payload, p_true)
        bis = _core.liftoff_bisection(vehicle.core, theta, alpha, payload, p_true, None, None, 400)
        assert bis is not None and ev.status == "liftoff"
        l_bis, m_bis = bis.L_crit, bis.outrigger
        assert names.CORNERS[m_bis] == ev.outrigger
        u = sim.pose_loads(vehicle, np.array([[theta, alpha, l_bis, payload]]))[0]
        m_ref = u[1] * math.sin(theta) + u[2] * math.cos(theta)
        assert abs(ev.M_crit - m_ref) <= 1e-6 * m_ref
        assert lo < ev.L_crit < hi


def test_stable_pose_says_so_plainly(vehicle):
    r = critical_load(vehicle, 0.0, math.radians(75), 0.0)
    assert r.status == "no_liftoff" and not r.lifts_off
    assert math.isnan(r.L_crit) and r.outrigger is None
    assert "no outrigger lifts off within the ladder range 12..32 m" in r.describe()


def test_unloaded_at_start_and_short_range(vehicle):
    ext = sim.Extensions(ground_outrigger=np.array([0.0, -0.05, 0.0, 0.0]))
    r = critical_load(vehicle, math.radians(120), math.radians(45), 270.0, ext=ext)
    assert r.status == "unloaded_at_start" and r.outrigger == "RL" and r.L_crit == 12.0
    assert "already at L = 12 m" in r.describe()
    r = critical_load(vehicle, math.radians(120), math.radians(45), 270.0, length_range=(12, 13))
    assert r.status == "no_liftoff" and "12..13 m" in r.describe()


def test_batch_matches_single_calls_and_keeps_order(vehicle, p_true):
    rng = np.random.default_rng(4)
    n = 257
    poses = np.column_stack(
        [
            np.radians(rng.uniform(-180, 180, n)),
            np.radians(rng.uniform(0, 75, n)),
            rng.uniform(0, 300, n),
        ]
    )
    p_sets = p_true * np.exp(0.05 * rng.standard_normal((n, 10)))
    res = critical_load_batch(vehicle, poses, p_sets, workers=2)
    assert res.status.shape == (n,) and res.failures == []
    assert {0, 1} <= set(res.status.tolist())  # some lift off, some are stable
    for i in (0, 5, 100, 256):
        one = critical_load(vehicle, *poses[i], p=p_sets[i])
        assert one.status == ("liftoff", "no_liftoff", "unloaded_at_start", "failed")[res.status[i]]
        assert (one.L_crit == res.L_crit[i]) or (math.isnan(one.L_crit) and np.isnan(res.L_crit[i]))
    one_core = critical_load_batch(vehicle, poses, p_sets, workers=1)
    np.testing.assert_array_equal(one_core.L_crit, res.L_crit)


def test_batch_bad_input_names_the_array(vehicle):
    with pytest.raises(_core.InputError, match=r"poses must have shape \(n, 3\)"):
        critical_load_batch(vehicle, np.zeros((4, 4)))
    # A bad row is a failed sample with its reason, never a failed batch.
    bad = np.zeros((3, 3))
    bad[1, 2] = np.nan
    res = critical_load_batch(vehicle, bad)
    assert [i for i, _ in res.failures] == [1] and "not finite" in res.failures[0][1]
    p = np.tile(vehicle.nominal_p, (3, 1))
    p[2, 8] = -1.0
    res = critical_load_batch(vehicle, np.zeros((3, 3)), p)
    assert [i for i, _ in res.failures] == [2]
    assert "p[8] (kWR) must be finite and > 0" in res.failures[0][1]
    with pytest.raises(_core.InputError, match="length_range"):
        critical_load(vehicle, 0.0, 0.5, 0.0, length_range=(20.0, 12.0))


def test_not_a_liftoff_ramp(vehicle, shared_dir, ramps):
    sweep = read_recording(shared_dir / "recordings" / "alpha_sweep_clean.json")
    with pytest.raises(LiftoffRampError, match=r"alpha_sweep_clean.json: key 'test' is 'sweep'"):
        measured_critical_load(sweep, vehicle)
    # Labelled a lift-off ramp, but the ladder does not extend.
    rec = ramps["p120"]
    held = type(rec)(
        name="held",
        vehicle=rec.vehicle,
        test="liftoff",
        sensors=rec.sensors,
        data=rec.data.copy(),
    )
    held.data[:, 3] = 16.0
    with pytest.raises(LiftoffRampError, match="column 'L' does not increase"):
        measured_critical_load(held, vehicle)
    # A ramp too short for the outrigger to unload.
    short = type(rec)(
        name="short", vehicle=rec.vehicle, test="liftoff", sensors=rec.sensors, data=rec.data[:400]
    )
    with pytest.raises(LiftoffRampError, match="no outrigger unloads"):
        measured_critical_load(short, vehicle)


def test_cli_liftoff_json_and_fig9(tmp_path, shared_dir, p_true, capsys):
    params = tmp_path / "p.json"
    params.write_text(json.dumps({"p": dict(zip(names.PARAM_NAMES, p_true.tolist(), strict=True))}))
    recs = [str(shared_dir / "recordings" / f"alpha_liftoff_{n}.json") for n in ("p120", "n135")]
    out = tmp_path / "lo.json"
    code = cli.main(
        ["liftoff", *recs, "--params", str(params), "--json", str(out), "--plots", str(tmp_path)]
    )
    assert code == 0
    text = capsys.readouterr().out
    assert "Table 1" in text and "Table 2" in text
    doc = json.loads(out.read_text())
    assert doc["command"] == "liftoff" and doc["vehicle"] == "alpha"
    assert {"version", "wall_s", "rows"} <= set(doc)
    keys = {"recording", "theta_deg", "outrigger", "M_crit_meas", "M_crit_sim", "err_rel"}
    keys |= {"L_crit_meas", "L_crit_sim", "err_L"}
    for row in doc["rows"]:
        assert keys <= set(row)
        assert abs(row["err_rel"]) < 0.005
        assert row["err_rel"] == pytest.approx(
            (row["M_crit_sim"] - row["M_crit_meas"]) / row["M_crit_meas"]
        )
    assert [r["outrigger"] for r in doc["rows"]] == ["FL", "FR"]
    assert (tmp_path / "liftoff_fig9.png").stat().st_size > 10_000


def test_cli_liftoff_bad_input_is_one_line(shared_dir, capsys):
    sweep = str(shared_dir / "recordings" / "alpha_sweep_clean.json")
    assert cli.main(["liftoff", sweep]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "alpha_sweep_clean.json: key 'test' is 'sweep', not 'liftoff'" in err


def test_a_payload_the_chassis_cannot_carry_is_located_and_refused(vehicle, shared_dir, capsys):
    """100 t in the cage tips alpha over at theta 0 even at the shortest length, and at no other
    quarter angle; 90 t it carries everywhere. montecarlo refuses the payload naming that angle."""
    assert first_tipping_angle(vehicle, [90.0, 180.0, 270.0], 45.0, 1.0e5) is None
    assert first_tipping_angle(vehicle, [90.0, 180.0, 270.0, 0.0], 45.0, 1.0e5) == 0.0
    assert first_tipping_angle(vehicle, [0.0, 90.0, 180.0, 270.0], 45.0, 9.0e4) is None
    path = str(shared_dir / "vehicles" / "alpha.toml")
    argv = ["montecarlo", "--vehicle", path, "--samples", "8", "--theta-deg", "90,0"]
    assert cli.main(argv + ["--payload", "100000"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "--payload 100000 kg" in err[0] and "tips over) at theta 0 deg" in err[0]

"""When nothing fits, characterise: a residual outside the catalogue comes out as a finding
`unexplained` at the right element with the shape of its extra force; the shape fit
(diagnose.characterise) reads linear / cubic / play / friction / settling series right.

The recordings with physics outside the catalogue are made here, apart from the diagnosis: the
simulator solves every pose (on a 1 s grid, interpolated between) with the ground height under
one plate or tyre that the effect asks for, then the sensor model of ladder_fast.io.sensors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from effects_injector import sensors_for, sweep_poses, variant_vehicle
from ladder_fast.diagnose import diagnose
from ladder_fast.diagnose.characterise import READINGS, shape_of_series
from ladder_fast.io.recording import COLUMNS, read_recording
from ladder_fast.io.sensors import synthesize_recording
from ladder_fast.model import sim

CORNERS = ("RR", "RL", "FR", "FL")

# ---------------------------------------------------------------------------------------------
# The shape fit on series with a known shape


def _series(seed: int = 1):
    """A deflection that goes up and down as a sweep loads an outrigger (rad), over 360 s."""
    t = np.linspace(0.0, 360.0, 1801)
    x = -3e-3 * (0.55 + 0.45 * np.sin(2 * np.pi * t / 180.0))
    return t, x, np.random.default_rng(seed)


def _coef(shape: dict, term: str) -> dict:
    hits = [b for b in shape["basis"] if b["term"] == term]
    assert hits, shape["basis"]
    return hits[0]


SD = 50.0  # N m: the noise of the series


@pytest.mark.parametrize(
    "kind, reading",
    [
        ("linear", "a stiffness change"),
        ("cubic", "stiffening"),
        ("play_one_sided", "play"),
        ("friction", "friction"),
        ("ramp", "settling"),
        ("ramp2", "settling"),
        ("step", "a step in time"),
    ],
)
def test_shape_reading_and_size(kind, reading):
    t, x, rng = _series()
    if kind == "linear":
        f, term, true = 2.0e6 * x, "linear", 2.0e6  # a hinge 2e6 N m/rad stiffer
    elif kind == "cubic":
        f, term, true = 5.0e12 * x**3, "cubic", 5.0e12
    elif kind == "play_one_sided":
        # the spring 2e6 N m/rad acts only beyond a knee: the extra is missing below it
        f, term, true = -2.0e6 * np.maximum(-1.5e-3 - x, 0.0), "kink_below", -2.0e6
    elif kind == "friction":
        f, term, true = 800.0 * np.sign(np.gradient(x, t)), "direction", 800.0
    elif kind == "ramp":
        f, term, true = 5.0 * t, "ramp", 5.0 * 360.0
    elif kind == "ramp2":  # a settling that speeds up
        f, term, true = 900.0 * (t / 360.0) ** 2, "ramp2", 900.0
    else:
        f, term, true = np.where(t > 130.0, 600.0, 0.0), "step", 600.0
    shape = shape_of_series(f + rng.normal(0.0, SD, len(t)), x, t, SD, unit="N m", xunit="rad")
    assert shape["reading"] == reading, shape["basis"]
    got = _coef(shape, term)
    assert got["coef"] == pytest.approx(true, rel=0.10), got
    lo, hi = got["ci95"]
    assert lo <= got["coef"] <= hi and hi - lo < 0.2 * abs(true)
    assert shape["r2"] > 0.9
    if kind == "play_one_sided":
        assert got["knee"] == pytest.approx(-1.5e-3, rel=0.10)
    if kind == "ramp":
        assert got["rate_per_s"] == pytest.approx(5.0, rel=0.10)
    if kind == "step":
        assert got["at_fraction_of_test"] * 360.0 == pytest.approx(130.0, abs=5.0)
    # the plot's points and curve, binned along the variable
    assert len(shape["points"]["x"]) == len(shape["curve"]["x"]) > 10
    assert shape["variable"] == ("time" if kind in ("ramp", "ramp2", "step") else "deflection")


def test_symmetric_dead_zone_is_play():
    """A deflection of both signs, a spring acting only beyond |x| > 1e-3."""
    t = np.linspace(0.0, 360.0, 1801)
    x = 3e-3 * np.sin(2 * np.pi * t / 120.0)
    f = 2.0e6 * (x - np.clip(x, -1e-3, 1e-3))
    rng = np.random.default_rng(2)
    shape = shape_of_series(f + rng.normal(0.0, SD, len(t)), x, t, SD)
    assert shape["reading"] == "play"
    got = _coef(shape, "deadzone")
    assert got["coef"] == pytest.approx(2.0e6, rel=0.10)
    assert got["half_width"] == pytest.approx(1e-3, rel=0.10)


def test_friction_loop_beside_a_stiffness_change():
    """A loop between loading directions on top of a linear change: friction dominates."""
    t, x, rng = _series(3)
    f = 900.0 * np.sign(np.gradient(x, t)) + 5.0e4 * x
    shape = shape_of_series(f + rng.normal(0.0, SD, len(t)), x, t, SD)
    assert shape["reading"] == "friction"
    assert _coef(shape, "direction")["coef"] == pytest.approx(900.0, rel=0.10)
    assert {-1, 1} <= set(shape["points"]["direction"])  # the two branches of the loop


def test_no_simple_shape_is_said_so():
    """An oscillation in time modulated by the deflection: nothing in the basis."""
    t, x, rng = _series(4)
    f = 1000.0 * np.tanh((x + 1.5e-3) / 5e-4) * np.sin(t / 20.0)
    shape = shape_of_series(f + rng.normal(0.0, SD, len(t)), x, t, SD)
    assert shape["reading"] == "no simple shape"
    assert shape["r2"] < 0.6


def test_pure_noise_has_no_terms():
    t, x, rng = _series(5)
    shape = shape_of_series(rng.normal(0.0, SD, len(t)), x, t, SD)
    assert [b["term"] for b in shape["basis"]] == ["const"]
    assert shape["reading"] == "no simple shape"


def test_readings_cover_every_term():
    assert set(READINGS.values()) == {
        "a stiffness change",
        "stiffening",
        "play",
        "friction",
        "settling",
        "a step in time",
    }


# ---------------------------------------------------------------------------------------------
# End to end: recordings with physics outside the catalogue


#: The test sweeps turn at 4 deg/s (0 -> 360 -> 0 deg in 180 s): half the rows of the
#: identification sweep, to keep the diagnoses short.
RATE_DEG = 4.0
DURATION = 720.0 / RATE_DEG


def _sweep_with_ground(vehicle, field: str, index: int, height, *, seed: int, name: str):
    """A sweep (as effects_injector.make_sweep, at RATE_DEG) whose ground under plate or tyre
    `index` (field "ground_outrigger" / "ground_wheel") is height(t, solve) (m) at each time,
    solve(h) the static result (y, q) of that pose with that ground: every pose of a 0.5 s
    grid solved with its own ground, the change interpolated onto the model's 0.02 s grid."""
    t_log = np.round(np.arange(0.0, DURATION + 1e-9, 0.1), 6)
    t_fine = np.round(np.arange(0.0, DURATION + 1e-9, 0.02), 6)
    alpha = math.radians(55.0)

    def poses(t):
        return sweep_poses(t, alpha, 29.0, 180.0, rate_deg=RATE_DEG)

    poses_log = poses(t_log)
    poses_fine = poses(t_fine)
    y = np.asarray(sim.simulate_static(vehicle, poses_fine).y)
    t_c = np.arange(0.0, DURATION + 1e-9, 0.5)
    poses_c = poses(t_c)
    dy = np.zeros((len(t_c), 16))
    for k in range(len(t_c)):
        pose = poses_c[k : k + 1]

        def solve(h, pose=pose):
            ground = np.zeros(4)
            ground[index] = h
            return sim.simulate_static(vehicle, pose, None, sim.Extensions(**{field: ground}))

        y0 = np.asarray(solve(0.0).y)[0]
        dy[k] = np.asarray(solve(height(t_c[k], solve)).y)[0] - y0
    for i in range(16):
        y[:, i] += np.interp(t_fine, t_c, dy[:, i])
    sensors = sensors_for(vehicle, 0.1)
    rng = np.random.default_rng(seed)
    return synthesize_recording(
        name,
        t_log,
        poses_log,
        y,
        sensors,
        vehicle=vehicle.name,
        test="sweep",
        t_y=t_fine,
        scale_phase=float(rng.uniform(0.0, sensors.scale_period)),
        incl_sample_period=float(vehicle.sensors["incl_period"]),
        rng=rng,
        notes=f"tests/test_diagnose_characterise.py: extra {field}[{index}]",
    )


def _unexplained(d) -> list:
    return [f for f in d.findings if f.effect == "unexplained"]


def test_plate_giving_way_in_a_band_of_loads_is_unexplained_at_that_outrigger(shared_dir, tmp_path):
    """Plate FR (alpha): the ground under it gives way by up to 1.5 mm, a sigmoid of the
    plate's load around 30 kN (a layer that yields above a load, then bottoms out: no catalogue
    effect, soft_ground is linear), nothing when unloaded."""
    vehicle = sim.load_vehicle(shared_dir / "vehicles" / "alpha.toml")
    m = CORNERS.index("FR")

    def height(t, solve):
        load = float(solve(0.0).y[0, m])
        return -1.5e-3 * 0.5 * (1.0 + np.tanh((load - 30e3) / 5e3)) if load > 0 else 0.0

    rec = _sweep_with_ground(vehicle, "ground_outrigger", m, height, seed=11, name="yield_FR")
    d = diagnose(rec, vehicle)
    assert d.verdict == "unexplained", d.summary()
    found = _unexplained(d)
    assert len(found) == 1, d.summary()
    f = found[0]
    assert f.location == "outrigger FR", f.evidence
    js = d.to_json()["findings"][-1]
    assert js["effect"] == "unexplained" and js["params"] == {} and js["ci95"] == {}
    shape = js["evidence"]["shape"]
    assert shape["element"] == "outrigger FR" and shape["quantity"] == "extra hinge torque"
    assert shape["points"]["x"] and shape["curve"]["x"]
    assert f.delta_ic > 10.0
    line = "unexplained at outrigger FR: extra hinge torque against deflection looks like "
    assert line + shape["reading"] in d.summary()
    # the figure of the shape
    from ladder_fast.diagnose.report import plot_diagnosis

    paths = plot_diagnosis(d, tmp_path)
    shape_png = [p for p in paths if p.name.endswith("_unexplained_1.png")]
    assert shape_png and shape_png[0].stat().st_size > 5000


def test_tyre_force_quadratic_in_time_on_another_truck_is_unexplained_at_that_wheel(
    shared_dir, tmp_path
):
    """Wheel RL of a heavier, longer truck: the tyre loses force quadratically in time (a slow
    leak that speeds up), up to 3 kN at the end of the sweep."""
    path = variant_vehicle(shared_dir / "vehicles" / "alpha.toml", tmp_path, "gamma")
    vehicle = sim.load_vehicle(path)
    j = CORNERS.index("RL")
    k_w = float(vehicle.nominal_p[8])

    def height(t, solve):
        return -3000.0 * (t / DURATION) ** 2 / k_w

    rec = _sweep_with_ground(vehicle, "ground_wheel", j, height, seed=12, name="leak_RL")
    d = diagnose(rec, vehicle)
    assert d.verdict == "unexplained", d.summary()
    found = _unexplained(d)
    assert len(found) == 1 and found[0].location == "wheel RL", found[0].evidence
    shape = found[0].evidence["shape"]
    assert shape["variable"] == "time", shape
    # the catalogue took a constant (ground_step) and a drift of that tyre's scale; what is
    # left, with the fit's parameters free beside it, is the whole quadratic: -3 kN at the end
    assert shape["reading"] == "settling", shape["basis"]
    assert _coef(shape, "ramp2")["coef"] == pytest.approx(-3000.0, rel=0.10), shape["basis"]


def test_hinge_torque_saturating_in_its_deflection_is_unexplained_at_that_outrigger(
    shared_dir, tmp_path
):
    """Hinge FL of a wider truck: an extra torque 20 kN m tanh(dbeta / 1 mrad) in the sense of
    its spring (as stiff again near zero, then a constant: a preloaded stop; no catalogue
    effect). On the static path an extra hinge torque tau moves the foot's rest position by
    length cos(beta0) tau / kL (MODEL.md sec. 3: the foot is at pivot + length d_m): the same
    as a ground that much higher under the plate, solved to a fixed point in dbeta."""
    path = variant_vehicle(
        shared_dir / "vehicles" / "alpha.toml", tmp_path, "delta", track_factor=1.15
    )
    vehicle = sim.load_vehicle(path)
    m = CORNERS.index("FL")
    lever = 2.6 * math.cos(math.radians(32.0))  # the variant's outrigger length, beta0
    k_l = float(vehicle.nominal_p[0])

    def height(t, solve):
        h = 0.0
        for _ in range(4):
            dbeta = float(solve(h).q[0, m])
            h = lever * 2.0e4 * math.tanh(dbeta / 1e-3) / k_l * -1.0
        return h

    rec = _sweep_with_ground(vehicle, "ground_outrigger", m, height, seed=13, name="stop_FL")
    d = diagnose(rec, vehicle)
    assert d.verdict == "unexplained", d.summary()
    found = _unexplained(d)
    assert len(found) == 1 and found[0].location == "outrigger FL", found[0].evidence
    shape = found[0].evidence["shape"]
    assert shape["quantity"] == "extra hinge torque" and shape["variable"] == "deflection"


@pytest.mark.parametrize("name", ["alpha_liftoff_p120", "alpha_liftoff_p150"])
def test_clean_and_catalogue_recordings_have_no_unexplained_finding(name, shared_dir, keys):
    vehicle = sim.load_vehicle(shared_dir / "vehicles" / "alpha.toml")
    d = diagnose(read_recording(shared_dir / "recordings" / f"{name}.json"), vehicle)
    assert d.verdict == ("clean" if keys[name]["clean"] else "explained"), d.summary()
    assert not _unexplained(d)


def test_step_in_one_inclinometer_is_a_step_in_that_channel(shared_dir):
    """A sensor-only pattern (phi2 reads 4.6e-4 rad more from t = 100 s: no catalogue effect
    has this shape) sits at the channel, its shape a step in time of that size, at that time."""
    vehicle = sim.load_vehicle(shared_dir / "vehicles" / "alpha.toml")
    rec = _sweep_with_ground(vehicle, "ground_outrigger", 0, lambda t, solve: 0.0, seed=5,
                             name="step_phi2")  # fmt: skip
    j = COLUMNS.index("phi2")
    rec.data[:, j] += np.where(rec.data[:, 0] > 100.0, 4.6e-4, 0.0)  # NaN cells stay NaN
    d = diagnose(rec, vehicle)
    assert d.verdict == "unexplained", d.summary()
    found = _unexplained(d)
    assert len(found) == 1 and found[0].location == "phi2", found[0].evidence
    shape = found[0].evidence["shape"]
    assert shape["kind"] == "channel" and shape["reading"] == "a step in time", shape["basis"]
    step = _coef(shape, "step")
    assert step["coef"] == pytest.approx(4.6e-4, rel=0.10)
    assert step["at_fraction_of_test"] * DURATION == pytest.approx(100.0, abs=3.0)

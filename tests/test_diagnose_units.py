"""Pieces of the diagnosis: the sensor chain, Jacobians against finite differences, the noise
statistics on pure noise, the effect catalogue against INTERFACE.md, the CLI end to end."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from effects_injector import make_liftoff
from ladder_fast import cli
from ladder_fast.diagnose import CATALOGUE, library
from ladder_fast.diagnose.candidates import Context
from ladder_fast.diagnose.data import RecordingData
from ladder_fast.diagnose.model import Effects, Plant, lag_filter, sensor_view
from ladder_fast.diagnose.refit import Component, ExtendedModel, lm_fit, screen
from ladder_fast.diagnose.residuals import ljung_box, smooth_projection
from ladder_fast.model import sim

# INTERFACE.md's table, and the README's extension of it: effect -> parameter names
INTERFACE_CATALOGUE = {
    "sensor_offset": ("value",),
    "sensor_gain": ("value",),
    "sensor_drift": ("rate",),
    "sensor_lag": ("tau",),
    "setup_offset": ("value",),
    "ground_step": ("value",),
    "ground_slope": ("slope_x", "slope_y"),
    "soft_ground": ("stiffness_factor",),
    "joint_friction": ("friction_torque",),
    "joint_play": ("play",),
    "joint_stiffening": ("k3",),
    "tyre_progressive": ("k3",),
    "payload_error": ("value",),
    "ladder_mode": ("freq_hz", "damping_ratio"),
    "unmodelled_mode": ("freq_hz", "damping_ratio"),
    "sensor_stuck": ("from_t",),
    "sensor_sign": (),
    "channel_swap": (),
    "clock_offset": ("delay",),
    "hinge_stiffness": ("factor",),
    "tyre_stiffness": ("factor",),
    "setup_settling": ("rate",),
    "setup_creep": ("value", "tau"),
    "setup_slip": ("value", "time"),
}


@pytest.fixture(scope="module")
def vehicle(shared_dir):
    return sim.load_vehicle(shared_dir / "vehicles" / "alpha.toml")


@pytest.fixture(scope="module")
def ramp(vehicle):
    return make_liftoff(vehicle, [], seed=5, theta_deg=120.0, l_end=24.0)


def test_catalogue_matches_interface():
    assert set(CATALOGUE) == set(INTERFACE_CATALOGUE)
    for c in library():
        assert c.names == INTERFACE_CATALOGUE[c.effect], c.effect


def test_lag_filter_exact_on_a_ramp():
    t = np.arange(0.0, 20.0, 0.1)
    x = 3.0 * t
    tau = 1.5
    y = lag_filter(x[:, None], t, tau)[:, 0]
    # response of a first-order lag to a ramp starting at rest: 3 (t - tau (1 - e^-t/tau))
    exact = 3.0 * (t - tau * (1.0 - np.exp(-t / tau)))
    np.testing.assert_allclose(y, exact, atol=1e-9)
    # a non-uniform grid gives the same
    t2 = np.sort(np.r_[t, t[:-1] + 0.037])
    y2 = lag_filter((3.0 * t2)[:, None], t2, tau)[:, 0]
    np.testing.assert_allclose(y2, 3.0 * (t2 - tau * (1.0 - np.exp(-t2 / tau))), atol=1e-9)


def test_noise_statistics_on_pure_noise():
    rng = np.random.default_rng(1)
    ps = [ljung_box(rng.normal(size=3000), 20)[1] for _ in range(200)]
    # p-values of white noise are about uniform
    assert 0.3 < np.mean(ps) < 0.7
    assert np.mean(np.array(ps) < 0.05) < 0.12
    q = [smooth_projection(rng.normal(size=2000), 40)[0] for _ in range(200)]
    assert abs(np.mean(q) - 40) < 3.0


def _model(vehicle, rec, comps):
    d = RecordingData.build(rec, vehicle.sensors)
    ctx = Context.build(vehicle, [d])
    pl = Plant(vehicle, d)
    free = ["kL", "kT1", "kB1", "kWR", "kWF"]
    return ExtendedModel(ctx, [pl], vehicle.nominal_p, free, comps), ctx


def test_jacobian_against_finite_differences(vehicle, ramp):
    lib = {c.effect: c for c in library()}
    comps = [
        Component(lib["setup_offset"], "FL"),
        Component(lib["soft_ground"], "RR"),
        Component(lib["sensor_gain"], "FO_FR"),
        Component(lib["sensor_lag"], ("phi1", "phi2", "phi3", "phi4")),
        Component(lib["payload_error"], None),
    ]
    model, _ = _model(vehicle, ramp, comps)
    z = model.z0()
    z[model.k0 :] = [1e-3, math.log(0.5), 0.03, 0.8, 40.0]
    r, jac = model.jacobian(z)
    steps = np.r_[np.full(model.n_p, 1e-5), np.full(model.n_d, 1e-4), 1e-6, 1e-4, 1e-5, 1e-3, 0.5]
    for k in range(model.nz):
        zp, zm = z.copy(), z.copy()
        zp[k] += steps[k]
        zm[k] -= steps[k]
        fd = (model.residual(zp) - model.residual(zm)) / (2 * steps[k])
        scale = max(np.max(np.abs(fd)), 1e-9)
        err = np.abs(jac[:, k] - fd)
        # a finite difference across a lift-off kink is no derivative: judge 99.5 % of cells
        assert np.quantile(err, 0.995) < 2e-3 * scale + 1e-6, k


def test_sensor_view_plate_weight_and_gain(vehicle, ramp):
    d = RecordingData.build(ramp, vehicle.sensors)
    y = np.zeros((len(d.t), 17))
    y[:, 0] = 1000.0
    eff = Effects()
    eff.gain[0] = 1.1
    v = sensor_view(y, eff, d)
    # the scale weighs the plate too: gain on force + plate weight
    np.testing.assert_allclose(v[:, 0], 1.1 * (1000.0 + d.plate))
    np.testing.assert_allclose(v[:, 1], d.plate)


def test_screening_finds_the_injected_offset(vehicle):
    rec = make_liftoff(
        vehicle,
        [{"effect": "setup_offset", "location": "RR", "value": 0.002}],
        seed=2,
        theta_deg=-120.0,
        l_end=24.0,
    )
    lib = library()
    model, ctx = _model(vehicle, rec, [])
    fit = lm_fit(model, model.z0())
    pairs = [Component(c, loc) for c in lib if c.applicable(ctx) for loc in c.locations(ctx)]
    pairs = [p for p in pairs if np.all(np.isfinite(p.candidate.neutral(p.location)))]
    rows = sorted(screen(model, fit, pairs), key=lambda r: -r.delta_chi2)
    best = rows[0]
    assert best.component.candidate.effect == "setup_offset" and best.component.location == "RR"
    assert abs(best.theta_lin[0] - 0.002) < 0.5 * 0.002


def test_cli_diagnose_end_to_end(tmp_path, shared_dir, capsys):

    rec = shared_dir / "recordings" / "alpha_liftoff_p120.json"
    out = tmp_path / "d.json"
    code = cli.main(
        ["diagnose", str(rec), "--json", str(out), "--plots", str(tmp_path / "figs"), "--quiet"]
    )
    assert code == 0, capsys.readouterr().err
    js = json.loads(out.read_text())
    assert js["command"] == "diagnose" and js["vehicle"] == "alpha"
    for k in ("verdict", "mismatch", "findings", "fit", "p_before", "p_after", "wall_s"):
        assert k in js
    assert js["verdict"] == "clean"
    assert sorted(p.name for p in (tmp_path / "figs").iterdir()) == [
        "alpha_liftoff_p120_diagnose_fit.png",
        "alpha_liftoff_p120_diagnose_residual.png",
    ]
    text = capsys.readouterr().out
    assert "verdict: clean" in text


def test_cli_diagnose_bad_input(tmp_path, capsys):

    code = cli.main(["diagnose", str(tmp_path / "nope.json"), "--quiet"])
    assert code == 2
    err = capsys.readouterr().err
    assert "nope.json" in err and "Traceback" not in err
    code = cli.main(["diagnose", "alpha_liftoff_p120", "--effects", "warp_drive", "--quiet"])
    assert code == 2
    assert "warp_drive" in capsys.readouterr().err

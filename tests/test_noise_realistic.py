"""Clean recordings with realistic noise (tests/effects_injector.py: coloured AR(1) noise up to
rho 0.98, levels 0.5-3 x the declared one, a slow wander of the inclinometers, spikes on one
channel, coarser rounding, and a combination) on two trucks: the diagnosis says "clean" (or
names the logger fault at its channel), never a physical effect, and estimates each channel's
noise level within 25 %; the identification's simultaneous intervals cover the truth on a
sweep with coloured noise."""

from __future__ import annotations

import numpy as np
import pytest
from effects_injector import make_liftoff, make_sweep, noise_level_of, variant_vehicle
from ladder_fast import names
from ladder_fast.diagnose import diagnose
from ladder_fast.identify import identify
from ladder_fast.model import sim
from ladder_fast.names import SENSOR_CHANNELS

INCL = SENSOR_CHANNELS[8:16]


@pytest.fixture(scope="module")
def trucks(shared_dir, tmp_path_factory):
    alpha = sim.load_vehicle(shared_dir / "vehicles" / "alpha.toml")
    path = variant_vehicle(
        shared_dir / "vehicles" / "alpha.toml", tmp_path_factory.mktemp("veh"), "beta"
    )
    return {"alpha": alpha, "beta": sim.load_vehicle(path)}


AR98 = {"white": 0.3, "ar": 1.0, "rho": 0.98}
AR90 = {"white": 0.5, "ar": 1.0, "rho": 0.9}
COMBO = {
    "white": 1.0,
    "ar": 1.5,
    "rho": 0.95,
    "wander": 1.0,
    "spikes": {"channel": "psi2", "count": 3, "size": 30.0},
}
# (truck, test, noise, options); a spike case names its channel
CASES = [
    ("alpha", "sweep", AR98, {"seed": 31}),
    ("beta", "liftoff", AR98, {"seed": 32, "theta_deg": 150.0}),
    ("alpha", "liftoff", AR90, {"seed": 33, "theta_deg": -150.0}),
    ("beta", "liftoff", {"white": 3.0}, {"seed": 34, "theta_deg": -150.0}),
    ("alpha", "liftoff", {"white": 0.5}, {"seed": 35, "theta_deg": 135.0}),
    ("alpha", "sweep", {"wander": 1.0}, {"seed": 36}),
    ("beta", "liftoff", {"wander": 1.0}, {"seed": 37, "theta_deg": 150.0}),
    ("alpha", "liftoff", {"spikes": {"channel": "phi3", "count": 5, "size": 25.0}}, {"seed": 38}),
    ("beta", "liftoff", {"white": 0.3, "quant": 2.0}, {"seed": 39, "theta_deg": 150.0}),
    ("beta", "sweep", COMBO, {"seed": 40, "alpha_deg": 45.0, "length": 26.0}),
    ("alpha", "liftoff", COMBO, {"seed": 41, "theta_deg": -150.0}),
]


def _id(case) -> str:
    truck, test, noise, _ = case
    kinds = "+".join(f"{k}{'' if isinstance(v, dict) else v}" for k, v in noise.items())
    return f"{truck}-{test}-{kinds}"


@pytest.mark.parametrize("truck, test, noise, opts", CASES, ids=[_id(c) for c in CASES])
def test_realistic_noise_is_no_physics(truck, test, noise, opts, trucks):
    veh = trucks[truck]
    maker = make_sweep if test == "sweep" else make_liftoff
    rec = maker(veh, [], noise=noise, **opts)
    d = diagnose(rec, veh)
    js = d.to_json()
    effects = [(f.effect, f.location) for f in d.findings]
    spikes = noise.get("spikes")
    if spikes:
        assert d.verdict == "explained", d.summary()
        assert effects == [("sensor_spikes", spikes["channel"])], d.summary()
        assert d.findings[0].params["count"] == spikes["count"]
        assert js["noise"][spikes["channel"]]["spikes"] == spikes["count"]
    else:
        assert d.verdict == "clean", d.summary()
        assert effects == [], d.summary()
    # the nominal fit misses nothing but noise
    assert js["mismatch"]["channels"] == [], d.summary()
    # the noise estimated beside the declared one: the stationary level within 25 %
    level = noise_level_of(noise, rec.sensors.with_vehicle_noise(veh.sensors))
    for c in INCL:
        est = js["noise"][c]["estimated_sigma"]
        assert abs(est / level[c] - 1.0) < 0.25, (c, est, level[c])
        assert js["noise"][c]["declared_sigma"] == pytest.approx(float(d.datas[0].sigma[8]))
    scales = [js["noise"][c]["estimated_sigma"] / level[c] for c in SENSOR_CHANNELS[4:8]]
    assert abs(float(np.median(scales)) - 1.0) < 0.25, scales
    if noise.get("rho", 0.0) >= 0.9 or noise.get("wander") or noise.get("white", 1.0) >= 2.0:
        assert any("not the declared white noise" in n for n in d.notes), d.summary()
    assert "estimated" in d.summary()


def test_identification_intervals_cover_truth_with_coloured_noise(trucks):
    """AR(1) noise with rho 0.9 on a clean sweep: the simultaneous 95 % intervals, inflated by
    the noise estimated from the residual, hold the true stiffness for every parameter (with
    the white-noise information they missed several)."""
    veh = trucks["alpha"]
    p_true = veh.nominal_p * np.array([1.04, 1.0, 0.97, 1.03, 1.0, 0.98, 1.02, 0.96, 1.05, 1.0])
    rec = make_sweep(veh, [], p=p_true, seed=42, noise=AR90)
    res = identify([rec], veh, seed=0)
    truth = dict(zip(names.PARAM_NAMES, p_true.tolist(), strict=True))
    missed = [n for n in res.identified if not res.ci95[n][0] <= truth[n] <= res.ci95[n][1]]
    assert not missed, {n: (res.ci95[n], truth[n]) for n in missed}
    # ... and they are not inflated out of use: every one within 3 % of the truth
    for n in res.identified:
        assert res.ci95[n][1] / res.ci95[n][0] < 1.2, n


def test_noise_spectrum_white_is_declared_and_ar_is_not():
    """White noise of the declared level: the spectrum is the declared one (1) above the
    wander cosines in nearly every band; AR(1) noise with rho 0.9: the low bands carry about
    (1 + rho) / (1 - rho) = 19 times the power, the high ones less than declared (floored)."""
    from ladder_fast.diagnose.residuals import WANDER_K, noise_spectrum

    rng = np.random.default_rng(7)
    n = 3600
    white = noise_spectrum(rng.normal(size=n), wander_allow=0.0)
    assert np.mean(white[WANDER_K:] == 1.0) > 0.9
    e = rng.normal(size=n) * np.sqrt(1 - 0.9**2)
    x = np.empty(n)
    x[0] = rng.normal()
    for k in range(1, n):
        x[k] = 0.9 * x[k - 1] + e[k]
    ar = noise_spectrum(x, wander_allow=0.0)
    assert 12.0 < ar[WANDER_K + 5] < 28.0
    assert ar[-1] == 1.0


def test_spike_rows_finds_isolated_outliers_only():
    from ladder_fast.diagnose.residuals import spike_rows

    rng = np.random.default_rng(8)
    x = rng.normal(size=2000)
    assert len(spike_rows(x)) == 0
    x[[300, 900, 1500]] += [25.0, -30.0, 20.0]
    assert spike_rows(x).tolist() == [300, 900, 1500]
    # a step is no spike, and neither are many outliers (structure)
    y = rng.normal(size=2000) + np.where(np.arange(2000) > 1000, 40.0, 0.0)
    assert len(spike_rows(y)) == 0
    z = rng.normal(size=2000)
    z[::50] += 30.0
    assert len(spike_rows(z)) == 0

"""A structured residual outside the effect library is reported as such: a step of one
inclinometer's reading halfway through a sweep (no catalogue effect has this shape) gives the
verdict "unexplained", located in that channel and in the second (decreasing) turn."""

from __future__ import annotations

import numpy as np
from effects_injector import make_sweep
from ladder_fast.diagnose import diagnose
from ladder_fast.io.recording import COLUMNS
from ladder_fast.model import sim


def test_step_in_one_inclinometer_is_unexplained(shared_dir):
    vehicle = sim.load_vehicle(shared_dir / "vehicles" / "alpha.toml")
    rec = make_sweep(vehicle, [], seed=5)
    j = COLUMNS.index("phi2")
    step = np.where(rec.data[:, 0] > 200.0, 4.6e-4, 0.0)  # 20 noise sigmas, from t = 200 s
    rec.data[:, j] += step  # NaN cells stay NaN
    d = diagnose(rec, vehicle)
    assert d.verdict == "unexplained", d.summary()
    js = d.to_json()
    assert "phi2" in js["mismatch"]["channels"]
    where = js["mismatch"]["where"]["swing_angle_deg"]
    assert where["decreasing"] and not where["increasing"], where
    # whatever was tried made it better, but not to the noise
    assert d.after.cost < d.before.cost
    assert d.after.chi2_reduced > 1.5

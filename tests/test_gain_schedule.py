"""The gain-scheduling grid (issue 15, item 3): modes followed by shape across the grid,
interpolation between grid points against a direct linearisation, contact branch changes
named, bad axes refused."""

from __future__ import annotations

import math

import numpy as np
import pytest
from ladder_fast.dynamics.gain_schedule import gain_schedule, mode_mac
from ladder_fast.dynamics.linear_models import linearize
from ladder_fast.errors import InputError
from ladder_fast.model import sim


@pytest.fixture(scope="module")
def vehicle(shared_dir):
    return sim.load_vehicle(shared_dir / "vehicles" / "alpha.toml")


@pytest.fixture(scope="module")
def swing_grid(vehicle):
    thetas = np.radians(np.arange(0.0, 181.0, 15.0))
    return gain_schedule(vehicle, thetas, [math.radians(45.0)], [22.0], payload=100.0)


def test_modes_are_followed_by_shape(swing_grid):
    g = swing_grid
    n = g.freq_hz.shape[-1]
    assert n >= 6
    for i in range(len(g.thetas)):
        model = g.models[i, 0, 0]
        here = sorted(m.freq_hz for m in model.modes)[: len(model.modes)]
        # each tracked frequency is one of the point's own modes, each used once
        tracked = g.freq_hz[i, 0, 0]
        assert len(set(np.round(tracked, 12))) == n
        assert all(np.min(np.abs(np.asarray(here) - f)) < 1e-12 for f in tracked)
    # a mode keeps its shape from one swing angle to the next (15 degrees apart)
    assert float(np.median(g.mac[1:, 0, 0, :])) > 0.95
    # and its frequency changes little: no jumps from sorting crossings
    jumps = np.abs(np.diff(g.freq_hz[:, 0, 0, :], axis=0)) / g.freq_hz[:-1, 0, 0, :]
    assert float(np.median(jumps)) < 0.05


def test_mac_is_one_for_the_same_shape_whatever_its_scale():
    v = np.array([1.0, 2.0 + 1.0j, -0.5])
    assert mode_mac(v, (3.0 - 2.0j) * v) == pytest.approx(1.0, abs=1e-12)
    assert mode_mac(np.array([1.0, 0.0]), np.array([0.0, 1.0])) == 0.0


def test_interpolation_matches_the_grid_and_a_direct_linearisation(vehicle):
    # all four plates down at 14 and 16 m (at 20-22 m the RL plate lifts: a branch change)
    lengths = [14.0, 16.0]
    g = gain_schedule(vehicle, [math.radians(90.0)], [math.radians(45.0)], lengths, payload=100.0)
    assert [g.models[0, 0, k].contact for k in range(2)] == [[True] * 4] * 2
    at = g.interpolate(math.radians(90.0), math.radians(45.0), 14.0)
    np.testing.assert_array_equal(at.A, g.models[0, 0, 0].A)
    mid = g.interpolate(math.radians(90.0), math.radians(45.0), 15.0)
    np.testing.assert_allclose(mid.A, 0.5 * (g.models[0, 0, 0].A + g.models[0, 0, 1].A))
    direct = linearize(vehicle, (math.radians(90.0), math.radians(45.0), 15.0, 100.0))
    f_mid = np.array([m.freq_hz for m in mid.modes])
    f_dir = np.array([m.freq_hz for m in direct.modes])
    assert len(f_mid) == len(f_dir)
    # the frequencies vary smoothly with L on one branch: midpoint within 0.1 % (8.8e-9 seen)
    assert np.max(np.abs(f_mid - f_dir) / f_dir) < 1e-3
    assert not mid.notes
    with pytest.raises(InputError, match="outside the grid"):
        g.interpolate(math.radians(90.0), math.radians(45.0), 17.0)


def test_a_contact_branch_change_inside_the_grid_is_named(vehicle, tmp_path):
    # at 150 degrees with 270 kg the FL plate lifts between 16 and 28 m (the lift-off ramps)
    lengths = np.arange(16.0, 28.1, 2.0)
    g = gain_schedule(vehicle, [math.radians(150.0)], [math.radians(45.0)], lengths, 270.0)
    contacts = [tuple(g.models[0, 0, k].contact) for k in range(len(lengths))]
    assert contacts[0] == (True, True, True, True)
    assert len(set(contacts)) > 1
    assert any("contact branch changes" in n and "lifted FL" in n for n in g.notes), g.notes
    k = next(i for i, c in enumerate(contacts) if c != contacts[0])
    between = 0.5 * (lengths[k - 1] + lengths[k])
    mid = g.interpolate(math.radians(150.0), math.radians(45.0), between)
    assert any("contact branch change" in n for n in mid.notes)
    files = g.plot(tmp_path)
    assert [f.name for f in files] == ["gain_schedule_L.png"]
    assert files[0].stat().st_size > 10_000


@pytest.mark.parametrize(
    "thetas, alphas, lengths, message",
    [
        ([], [0.7], [22.0], "thetas: one or more finite values"),
        ([0.5, 0.2], [0.7], [22.0], "thetas: values must increase"),
        ([0.5], [float("nan")], [22.0], "alphas: one or more finite values"),
        ([0.5], [0.7], [99.0], "outside the vehicle's range"),
        ([90.0], [0.7], [22.0], "degrees"),
    ],
)
def test_bad_axes_are_input_errors(vehicle, thetas, alphas, lengths, message):
    with pytest.raises(InputError, match=message):
        gain_schedule(vehicle, thetas, alphas, lengths)

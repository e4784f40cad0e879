"""Joint friction and joint play as model extensions of the statics (Extensions.friction_torque,
stick_stiffness, play): neutral when off, the play law, hysteresis of a sweep, |T| <= Tf, the
batch and the sensitivities, the friction recording reproduced to the noise, and the errors."""

from __future__ import annotations

import numpy as np
import pytest
from ladder_fast import _core
from ladder_fast.io.recording import read_recording
from ladder_fast.model import sim

FR = 2


@pytest.fixture(scope="module")
def vehicle(shared_dir):
    return sim.load_vehicle(shared_dir / "vehicles" / "alpha.toml")


def sweep(step_deg: float = 1.0) -> np.ndarray:
    """Poses of a 0 -> 360 -> 0 deg sweep at alpha 55 deg, L 29 m, payload 180 kg."""
    up = np.arange(0.0, 360.0 + 1e-9, step_deg)
    th = np.concatenate([up, up[-2::-1]])
    n = th.size
    return np.column_stack(
        [np.radians(th), np.full(n, np.radians(55.0)), np.full(n, 29.0), np.full(n, 180.0)]
    )


def friction_fr(tf: float = 6000.0) -> sim.Extensions:
    return sim.Extensions(friction_torque=np.array([0.0, 0.0, tf, 0.0]))


def hysteresis(y: np.ndarray) -> np.ndarray:
    """Largest |y(up) - y(down)| at equal swing angle, per channel."""
    half = (y.shape[0] - 1) // 2
    return np.abs(y[: half + 1] - y[::-1][: half + 1]).max(axis=0)


def test_zero_joint_effects_reproduce_the_nominal_model(vehicle):
    poses = sweep(2.0)
    base = sim.simulate_static(vehicle, poses)
    zero = sim.simulate_static(vehicle, poses, ext=sim.Extensions(stick_stiffness=1e7))
    path = _core.static_path(vehicle.core, sim.pose_loads(vehicle, poses))
    q, y, c = path.q, path.y, path.contact
    for r in (base, zero):
        assert np.array_equal(r.q, q)
        assert np.array_equal(r.y, y)
        assert np.array_equal(r.contact, c)
        assert np.all(r.friction_torque == 0.0)
    s0 = sim.static_sensitivity(vehicle, poses)
    s1 = sim.static_sensitivity(vehicle, poses, joint_derivatives=True)
    assert s0.dy_dj is None and s1.dy_dj.shape == (poses.shape[0], 16, _core.NJ)
    # the same derivatives in two forms (adjoint without joint effects, direct with them)
    for a, b in ((s0.dy_dp, s1.dy_dp), (s0.dy_de, s1.dy_de)):
        scale = np.max(np.abs(a), axis=(0, 2), keepdims=True)  # per output channel
        assert np.max(np.abs(a - b) / np.maximum(scale, 1e-300)) < 1e-10
    p_sets = np.vstack([vehicle.nominal_p, 1.1 * vehicle.nominal_p])
    yb, ok, _ = sim.static_outputs_batch(vehicle, poses, p_sets)
    j0 = np.tile(sim.Extensions().joint_vector(), (2, 1))
    yj, okj, _ = sim.static_outputs_batch(vehicle, poses, p_sets, j_sets=j0)
    assert ok.all() and okj.all() and np.array_equal(yb, yj)


def test_joint_vector_layout():
    ext = sim.Extensions(
        friction_torque=np.array([1.0, 2.0, 3.0, 4.0]),
        stick_stiffness=5.0,
        play=np.array([6.0, 7.0, 8.0, 9.0]),
    )
    assert ext.has_joint_effects()
    np.testing.assert_array_equal(ext.joint_vector(), np.arange(1.0, 10.0))
    assert list(_core.JOINT_PARAM_NAMES)[4] == "stick_stiffness"
    assert not sim.Extensions().has_joint_effects()
    assert ext.vector().shape == (_core.NE,)


def test_play_follows_its_torque_law(vehicle):
    """At every equilibrium the torque the rest of the model puts on a joint (the nominal
    residual plus kL dbeta) is balanced by -kL sign(dbeta) max(|dbeta| - play, 0)."""
    play = np.array([1e-3, 2e-3, 5e-4, 3e-3])
    poses = sweep(10.0)
    r = sim.simulate_static(vehicle, poses, ext=sim.Extensions(play=play))
    r0 = sim.simulate_static(vehicle, poses)
    loads = sim.pose_loads(vehicle, poses)
    kl = vehicle.nominal_p[0]
    worst = 0.0
    for i in range(poses.shape[0]):
        x = np.concatenate([r.q[i], np.zeros(13)])
        st = _core.evaluate_state(vehicle.core, x, loads[i], [bool(b) for b in r.contact[i]])
        resid = st.M @ st.xdot[13:]  # r(q, 0, u) of M qdd = r
        d = r.q[i, :4]
        applied = resid[:4] + kl * d
        spring = -kl * np.sign(d) * np.maximum(np.abs(d) - play, 0.0)
        worst = max(worst, float(np.max(np.abs(applied + spring) / (1.0 + np.abs(applied)))))
    assert worst < 1e-6
    # The play lets the loaded joints turn further (by about the play) than without.
    loaded = r.contact & r0.contact
    extra = np.abs(r.q[:, :4]) - np.abs(r0.q[:, :4])
    assert np.all(extra[loaded] > 0.0)
    # An unloaded leg hangs on the end of its play (its weight pulls it there).
    lifted = ~r.contact
    assert lifted.any()
    assert np.all(np.abs(r.q[:, :4])[lifted] >= np.broadcast_to(play, lifted.shape)[lifted])


def test_friction_makes_the_sweep_hysteretic(vehicle):
    poses = sweep(1.0)
    on = sim.simulate_static(vehicle, poses, ext=friction_fr(6000.0))
    off = sim.simulate_static(vehicle, poses)
    h_on, h_off = hysteresis(on.y), hysteresis(off.y)
    # without friction only the static solver's tolerance: its stop at a step below
    # 1e-13 (1 + 1e3 |q|) (about 1e-12 m) is 1e-4 N through kG = 1e8 N/m (measured 4e-6 N)
    assert h_off[FR] < 1e-4
    assert 500.0 < h_on[FR] < 2000.0  # 925 N for 6000 N m on FR
    # The friction torque never exceeds Tf, and the joint does slip somewhere.
    t = on.friction_torque[:, FR]
    assert np.abs(t).max() <= 6000.0 * (1 + 1e-12)
    assert np.sum(np.abs(t) >= 6000.0 * (1 - 1e-9)) > 10
    assert np.all(on.friction_torque[:, [0, 1, 3]] == 0.0)


def test_friction_path_converges_with_the_step(vehicle):
    fine = sim.simulate_static(vehicle, sweep(0.125), ext=friction_fr())
    coarse = sim.simulate_static(vehicle, sweep(1.0), ext=friction_fr())
    # Compare on the common 1-deg grid.
    err = np.abs(fine.y[::8, FR] - coarse.y[:, FR]).max()
    assert err < 1.0


def test_batch_carries_joint_sets(vehicle):
    poses = sweep(4.0)
    p_sets = np.vstack([vehicle.nominal_p] * 3)
    j_sets = np.vstack(
        [
            sim.Extensions().joint_vector(),
            friction_fr(6000.0).joint_vector(),
            sim.Extensions(play=np.full(4, 1e-3)).joint_vector(),
        ]
    )
    yb, ok, msgs = sim.static_outputs_batch(vehicle, poses, p_sets, j_sets=j_sets)
    assert ok.all(), msgs
    for k, ext in enumerate([None, friction_fr(6000.0), sim.Extensions(play=np.full(4, 1e-3))]):
        np.testing.assert_array_equal(yb[k], sim.simulate_static(vehicle, poses, ext=ext).y)
    with pytest.raises(_core.InputError):
        sim.static_outputs_batch(vehicle, poses, p_sets, j_sets=j_sets[:2])


def test_joint_sensitivity_matches_finite_differences(vehicle):
    """dy/dTf, dy/dplay and dy/dkL through the slip history, against central differences
    on a path that keeps its contact flags under the perturbation (away from kinks)."""
    th = np.concatenate([np.arange(60.0, 121.0, 2.0), np.arange(118.0, 79.0, -2.0)])
    poses = np.column_stack(
        [np.radians(th), np.full(th.size, np.radians(55.0)), np.full(th.size, 29.0)]
        + [np.full(th.size, 180.0)]
    )
    ext = sim.Extensions(
        friction_torque=np.array([3000.0, 0.0, 6000.0, 2000.0]), play=np.array([0, 1e-3, 0, 5e-4])
    )
    sens = sim.static_sensitivity(vehicle, poses, ext=ext)
    j = ext.joint_vector()
    for col in [0, 2, 3, 6, 8]:
        h = 1e-4 * j[col]
        jp, jm = j.copy(), j.copy()
        jp[col] += h
        jm[col] -= h
        loads = sim.pose_loads(vehicle, poses)
        yp = _core.static_path_joints(vehicle.core, loads, None, None, jp).y
        ym = _core.static_path_joints(vehicle.core, loads, None, None, jm).y
        fd = (yp - ym) / (2 * h)
        an = sens.dy_dj[:, :, col]
        assert np.abs(fd - an).max() <= 2e-3 * np.abs(an).max(), col


def test_friction_recording_is_reproduced_to_the_noise(shared_dir, keys, vehicle):
    """The shared friction recording (6000 N m on FR) is fitted to the sensor noise by the
    model with that friction and the true stiffness; without it FO_FR misses by ~10x."""
    name = "alpha_sweep_friction_FR"
    effect = keys[name]["effects"][0]
    rec = read_recording(shared_dir / "recordings" / f"{name}.json")
    p = np.array(keys[name]["p_true"])
    poses = sim.poses_from_recording(rec)
    ext = sim.Extensions(
        friction_torque=np.array([0.0, 0.0, effect["friction_torque"], 0.0]),
        stick_stiffness=effect["stick_stiffness"],
    )
    rms = {}
    for label, e in [("with", ext), ("without", None)]:
        y = sim.simulate_static(vehicle, poses, p, e).y.copy()
        y[:, :4] += vehicle.sensors["plate_weight"]  # always on an outrigger's scale
        rms[label] = np.sqrt(np.nanmean((rec.y - y) ** 2, axis=0))
    assert rms["with"][FR] < 40.0  # noise 20 N and 98.1 N steps: about 35 N
    assert rms["without"][FR] > 5 * rms["with"][FR]


def test_joint_effects_are_validated_and_refused_by_the_dynamic_batch(vehicle):
    t = np.array([0.0, 1.0])
    poses = sweep(180.0)[:2]
    # a single dynamic run carries them (tests/test_joint_dynamics.py), the batch does not
    ((msg, res),) = sim.simulate_dynamic_batch(vehicle, [t], [poses], ext=[friction_fr()])
    assert res is None and "dynamic batch" in msg
    with pytest.raises(_core.InputError, match="friction_torque_RR"):
        sim.simulate_static(
            vehicle, poses, ext=sim.Extensions(friction_torque=np.array([-1.0, 0, 0, 0]))
        )
    with pytest.raises(_core.InputError, match="stick_stiffness"):
        sim.simulate_static(vehicle, poses, ext=sim.Extensions(play=np.ones(4), stick_stiffness=0))

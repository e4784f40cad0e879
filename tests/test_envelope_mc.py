"""Monte Carlo of the dynamic outreach limit (`dynamics.envelope_mc`, `ladder-fast envelope
--samples`): zero spread gives the nominal limit exactly, a fixed seed's quantiles are ordered
and centred on the nominal limit, every sample's dynamic limit lies below its static one, the
draws are the static study's, and a Dask cluster gives the local numbers."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from ladder_fast import cli
from ladder_fast.dynamics.envelope_mc import run_envelope_montecarlo
from ladder_fast.dynamics.maneuvers import get_maneuver
from ladder_fast.liftoff import montecarlo as mc
from ladder_fast.model import sim

THETAS = [150.0]


@pytest.fixture(scope="module")
def vehicle(shared_dir: Path) -> sim.Vehicle:
    return sim.load_vehicle(shared_dir / "vehicles" / "alpha.toml")


@pytest.fixture(scope="module")
def maneuver(vehicle):
    return get_maneuver("elevation_start_stop", vehicle)


@pytest.fixture(scope="module")
def reference(vehicle, maneuver):
    return run_envelope_montecarlo(vehicle, THETAS, maneuver, 16, seed=7, tol=0.02, workers=2)


def test_zero_spread_gives_the_nominal_limit_exactly(vehicle, maneuver):
    r = run_envelope_montecarlo(
        vehicle, THETAS, maneuver, 3, seed=1, tol=0.02, spread=mc.Spread(), workers=2
    )
    (row,) = r.per_theta()
    q = row["L_crit_dynamic_quantiles"]
    assert q["0.05"] == q["0.5"] == q["0.95"] == row["L_crit_dynamic_nominal"]
    assert np.all(r.dynamic[:, 0] == row["L_crit_dynamic_nominal"])
    qs = row["L_crit_static_quantiles"]
    assert qs["0.5"] == row["L_crit_static_nominal"]


def test_quantiles_ordered_and_centred_on_the_nominal_limit(reference):
    (row,) = reference.per_theta()
    q = row["L_crit_dynamic_quantiles"]
    assert q["0.05"] < q["0.5"] < q["0.95"]
    # The default spread (5 % stiffness, 1 mm set-up, 10 kg, 0.5 deg) moves the limit by about
    # 0.5 m (sample sd); the median of 16 has a standard error of about 0.16 m: 3 of them.
    d = reference.dynamic[:, 0]
    assert 0.2 < np.std(d) < 1.0
    assert abs(q["0.5"] - row["L_crit_dynamic_nominal"]) < 0.5
    # every sample: the maneuver costs length (dynamic below its own static limit)
    assert np.all(reference.dynamic < reference.static)
    # the quantiles are samples' values (the empirical distribution's inverse)
    assert q["0.5"] in d and q["0.05"] == d.min()
    assert row["p_no_dynamic_limit"] == 0.0
    assert 10.0 < row["loss_pct_median"] < 25.0


def test_draws_are_the_static_studys(vehicle, maneuver, reference):
    # sample 0's static limit is the static Monte Carlo's critical length of its inputs
    plan = mc.StudyPlan(
        vehicle_toml="", vehicle_source="", p0=vehicle.nominal_p, e0=sim.Extensions().vector(),
        spread=mc.DEFAULT_SPREAD, theta=np.radians(THETAS), alpha=np.radians(45.0),
        payload=0.0, length_range=(12.0, 32.0), seed=7, samples=16, block_size=1024,
        n_bins=1, varied=(),
    )  # fmt: skip
    p, e, payload, jitter, _ = mc.draw_block(plan, 0)
    from ladder_fast.liftoff.liftoff import critical_load

    c = critical_load(vehicle, np.radians(THETAS[0]) + jitter[3], np.radians(45.0), payload[3],
                      p=p[3], ext=e[3])  # fmt: skip
    assert reference.static[3, 0] == pytest.approx(c.L_crit, abs=1e-9)


def test_dask_local_cluster_gives_the_local_numbers(vehicle, maneuver, reference):
    distributed = pytest.importorskip("distributed")
    with (
        distributed.LocalCluster(
            n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        r = run_envelope_montecarlo(
            vehicle, THETAS, maneuver, 16, seed=7, tol=0.02, executor=client
        )
    assert np.array_equal(r.dynamic, reference.dynamic)
    assert np.array_equal(r.static, reference.static)
    assert r.per_theta() == reference.per_theta()
    assert r.scheduler is not None and r.scheduler.startswith("inproc://")


def test_cli_samples_json(tmp_path, capsys):
    out = tmp_path / "mc.json"
    args = ["envelope", "--vehicle", "alpha", "--theta-deg", "150", "--tol", "0.05"]
    args += ["--samples", "4", "--seed", "3", "--json", str(out), "--quiet"]
    assert cli.main(args) == 0, capsys.readouterr().err
    d = json.loads(out.read_text())["montecarlo"]
    assert d["samples"] == 4 and d["seed"] == 3
    (row,) = d["per_theta"]
    q = row["L_crit_dynamic_quantiles"]
    assert q["0.05"] <= q["0.5"] <= q["0.95"] < row["L_crit_static_quantiles"]["0.95"]


@pytest.mark.parametrize(
    "extra,words",
    [
        (["--samples", "0"], ["--samples 0", "1 .. 100000"]),
        (["--scheduler", "tcp://x:1"], ["--scheduler tcp://x:1", "needs --samples"]),
        (["--samples", "2", "--spread", "missing.json"], ["missing.json"]),
    ],
)
def test_cli_bad_monte_carlo_options(tmp_path, capsys, monkeypatch, extra, words):
    monkeypatch.chdir(tmp_path)
    code = cli.main(["envelope", "--vehicle", "alpha", "--theta-deg", "150", "--quiet", *extra])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1
    for w in words:
        assert w in err[0]

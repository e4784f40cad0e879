"""Monte Carlo study: seed reproducibility, chunk independence, Dask path, physics, bad specs."""

from __future__ import annotations

import json
import math
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
import pytest
from ladder_fast import cli
from ladder_fast.liftoff import liftoff
from ladder_fast.liftoff import montecarlo as mc
from ladder_fast.model import sim

THETAS = [120.0, 180.0]
PAYLOAD = 270.0


@pytest.fixture(scope="module")
def vehicle(shared_dir):
    return sim.load_vehicle(shared_dir / "vehicles" / "alpha.toml")


@pytest.fixture(scope="module")
def p_true(keys):
    return np.array(keys["alpha_sweep_clean"]["p_true"])


def run(vehicle, p, samples=2500, **kw):
    kw.setdefault("seed", 11)
    return mc.run_montecarlo(vehicle, THETAS, samples, payload=PAYLOAD, p=p, **kw)


def numbers(result: mc.MonteCarloResult) -> dict:
    """Everything but timings and the chunk count."""
    out = result.to_json()
    for k in ("samples_per_s", "evaluations_per_s", "chunks"):
        out.pop(k)
    return out


@pytest.fixture(scope="module")
def reference(vehicle, p_true):
    """The local study: 2500 samples (3 blocks, the last one partial), default chunking."""
    return run(vehicle, p_true)


def test_reproducible_from_seed(vehicle, p_true, reference):
    again = run(vehicle, p_true)
    assert numbers(again) == numbers(reference)
    other = run(vehicle, p_true, seed=12)
    assert numbers(other)["per_theta"] != numbers(reference)["per_theta"]


def test_same_numbers_for_any_chunking_and_workers(vehicle, p_true, reference):
    for chunk_blocks, workers in ((1, 1), (2, 2), (5, None)):
        r = run(vehicle, p_true, chunk_blocks=chunk_blocks, workers=workers)
        assert numbers(r) == numbers(reference), (chunk_blocks, workers)
    with ThreadPoolExecutor(2) as ex:
        r = run(vehicle, p_true, executor=ex, chunk_blocks=1, workers=1)
    assert numbers(r) == numbers(reference)


def test_dask_local_cluster_gives_the_local_numbers(vehicle, p_true, reference):
    distributed = pytest.importorskip("distributed")
    with (
        distributed.LocalCluster(
            n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        seen = []
        r = run(
            vehicle, p_true, executor=client, chunk_blocks=1, progress=lambda d, n: seen.append(d)
        )
    assert numbers(r) == numbers(reference)
    assert r.chunks == 3 and seen == [1024, 2048, 2500]


def test_zero_spread_median_is_the_deterministic_critical_length(vehicle, p_true):
    r = run(vehicle, p_true, samples=300, spread=mc.Spread())
    for theta, row in zip(THETAS, r.per_theta, strict=True):
        det = liftoff.critical_load(vehicle, math.radians(theta), math.radians(45), PAYLOAD, p_true)
        qs = row["L_crit_quantiles"]
        assert qs["0.05"] == qs["0.5"] == qs["0.95"] == det.L_crit == row["L_crit_nominal"]
        for length, prob in row["p_liftoff"].items():
            assert prob == (1.0 if det.L_crit <= float(length) else 0.0)
        assert row["outrigger_share"][det.outrigger] == 1.0
    assert r.sensitivity == {}


def test_streamed_quantiles_match_the_samples(vehicle, p_true, reference):
    """The histogram quantiles against numpy on the very same samples (drawn again)."""
    plan_like = run(vehicle, p_true, samples=1500)
    L = []
    for b in range(2):
        p, e, payload, jitter, _ = mc.draw_block(_plan(vehicle, p_true, 1500), b)
        poses = np.column_stack(
            [math.radians(120) + jitter, np.full(len(p), math.radians(45)), payload]
        )
        L.append(liftoff.critical_load_batch(vehicle, poses, p, e).L_crit)
    L = np.concatenate(L)
    got = plan_like.per_theta[0]["L_crit_quantiles"]
    for q in ("0.05", "0.5", "0.95"):
        assert abs(got[q] - np.quantile(L, float(q))) <= 1e-3  # one histogram bin
    for length, prob in plan_like.per_theta[0]["p_liftoff"].items():
        assert prob == np.mean(L <= float(length))


def _plan(vehicle, p, samples):
    """The plan run_montecarlo builds for `run` (to draw the same samples here)."""
    spread = mc.DEFAULT_SPREAD
    return mc.StudyPlan(
        vehicle_toml=vehicle.path.read_text(),
        vehicle_source=str(vehicle.path),
        p0=np.asarray(p, float),
        e0=sim.Extensions().vector(),
        spread=spread,
        theta=np.radians(THETAS),
        alpha=math.radians(45),
        payload=PAYLOAD,
        length_range=(12.0, 32.0),
        seed=11,
        samples=samples,
        block_size=1024,
        n_bins=20,
        varied=tuple(mc.INPUT_NAMES.index(n) for n in spread.varied()),
    )


def test_sensitivity_finds_the_driving_input(vehicle, p_true, reference):
    # With the default spread the ground height under the unloading plate drives L_crit at
    # +120 deg (FL unloads); the 1 mm spread matters more than 5 % on any stiffness.
    s120 = reference.per_theta[0]["sensitivity"]
    assert max(s120, key=lambda k: s120[k] or 0) == "ground_FL"
    assert sum(v for v in s120.values() if v) < 1.1
    only = mc.Spread(ground=(mc.Dist(), mc.Dist(), mc.Dist(), mc.Dist("normal", 0.002)))
    r = run(vehicle, p_true, samples=1200, spread=only)
    assert r.sensitivity["ground_FL"] > 0.95 and list(r.sensitivity) == ["ground_FL"]


def test_spread_from_identify_json_and_result(vehicle):
    obj = {"p": {}, "ci95": {"kWF": [4.0e6, 4.4e6]}, "z_interval": 2.0}
    sp = mc.spread_from_params(obj, "p.json")
    i = mc.PARAM_NAMES.index("kWF")
    assert sp.stiffness_std[i] == pytest.approx(math.log(1.1) / 4.0)
    assert sp.stiffness_std[mc.PARAM_NAMES.index("kL")] == 0.0
    assert mc.spread_from_params({"p": {}}, "p.json") is None

    @dataclass
    class Identified:
        identified: list
        covariance: np.ndarray

    cov = np.array([[0.01**2, 0.5 * 0.01 * 0.02], [0.5 * 0.01 * 0.02, 0.02**2]])
    sp = mc.spread_from_identification(Identified(["kL", "kWR"], cov))
    assert sp.to_json()["stiffness_correlated"] is True
    c = sp.cholesky()
    np.testing.assert_allclose(c @ c.T, sp.stiffness_cov, atol=1e-15)


@pytest.mark.parametrize(
    ("spec", "match"),
    [
        ({}, "the spread spec is empty"),
        ({"payload": 10}, "key 'payload': unknown"),
        ({"stiffness": {"kX": 0.1}}, "key 'stiffness.kX': unknown parameter"),
        ({"stiffness": {"kL": -0.1}}, "key 'stiffness.kL': must be >= 0"),
        ({"stiffness": {"kL": {"ci95": [2, 1]}}}, "key 'stiffness.kL.ci95'"),
        ({"ground_height_m": {"gauss": 0.1}}, "key 'ground_height_m'"),
        ({"theta_deg": "1"}, "key 'theta_deg': expected a finite number"),
        ([1, 2], "expected a JSON object"),
    ],
)
def test_bad_spread_spec_names_the_key(spec, match):
    with pytest.raises(mc.SpreadError, match=match):
        mc.parse_spread(spec, "spec.json")


def test_spread_spec_applies_per_key():
    sp, from_params = mc.parse_spread(
        {
            "stiffness": {"kWF": {"rel_std": 0.1}, "kL": 0},
            "payload_kg": {"uniform": 30},
            "ground_height_m": {"FL": 0.003},
            "theta_deg": 1.0,
            "stiffness_from_params": False,
        },
        "spec.json",
    )
    assert not from_params
    assert sp.stiffness_std[mc.PARAM_NAMES.index("kWF")] == 0.1
    assert sp.stiffness_std[0] == 0.0
    assert sp.payload == mc.Dist("uniform", 30.0)
    assert sp.ground[3] == mc.Dist("normal", 0.003) and sp.ground[0] == mc.DEFAULT_SPREAD.ground[0]
    assert sp.theta.scale == pytest.approx(math.radians(1.0))


def test_cli_montecarlo_json_and_polar_plot(tmp_path, capsys):
    out = tmp_path / "mc.json"
    spread = tmp_path / "spread.json"
    spread.write_text(json.dumps({"ground_height_m": 0.002, "payload_kg": {"uniform": 20}}))
    args = ["montecarlo", "--vehicle", "alpha", "--samples", "600", "--theta-deg", "90:181:45"]
    args += ["--payload", "270", "--seed", "3", "--spread", str(spread), "--lengths", "20,24"]
    code = cli.main([*args, "--json", str(out), "--plots", str(tmp_path)])
    assert code == 0
    text = capsys.readouterr().out
    assert "samples/s" in text and "sensitivity" in text
    doc = json.loads(out.read_text())
    assert doc["command"] == "montecarlo" and doc["vehicle"] == "alpha" and doc["samples"] == 600
    assert [r["theta_deg"] for r in doc["per_theta"]] == [90.0, 135.0, 180.0]
    for row in doc["per_theta"]:
        assert set(row["L_crit_quantiles"]) == {"0.05", "0.5", "0.95"}
        q = row["L_crit_quantiles"]
        assert q["0.05"] <= q["0.5"] <= q["0.95"]
        assert set(row["p_liftoff"]) == {"20", "24"}
    assert doc["samples_per_s"] > 0 and doc["seed"] == 3
    assert set(doc["sensitivity"]) >= {"ground_RR", "ground_FL", "payload", "kL"}
    assert (tmp_path / "montecarlo_outreach.png").stat().st_size > 10_000
    # The same seed again gives the same numbers.
    out2 = tmp_path / "mc2.json"
    assert cli.main([*args, "--json", str(out2), "--workers", "1", "--chunk", "1024"]) == 0
    doc2 = json.loads(out2.read_text())
    assert doc2["per_theta"] == doc["per_theta"] and doc2["sensitivity"] == doc["sensitivity"]


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        (["--spread", "EMPTY"], "the spread spec is empty"),
        (["--spread", "BADKEY"], "key 'ground_height': unknown"),
        (["--theta-deg", "abc"], "--theta-deg 'abc'"),
        (["--samples", "0"], "--samples 0"),
        (
            ["--scheduler", "tcp://127.0.0.1:9", "--scheduler-timeout", "1"],
            # "cannot connect" with dask, "needs dask[distributed]" without (both exit 2)
            "--scheduler tcp://127.0.0.1:9: ",
        ),
    ],
)
def test_cli_montecarlo_bad_input(tmp_path, capsys, extra, match):
    (tmp_path / "EMPTY").write_text("{}")
    (tmp_path / "BADKEY").write_text('{"ground_height": 0.001}')
    extra = [str(tmp_path / x) if x in ("EMPTY", "BADKEY") else x for x in extra]
    args = ["montecarlo", "--vehicle", "alpha", "--samples", "10", "--theta-deg", "120"]
    base = dict(zip(args[1::2], args[2::2], strict=True))
    base.update(dict(zip(extra[::2], extra[1::2], strict=True)))
    argv = ["montecarlo"] + [x for kv in base.items() for x in kv]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and match in err


def test_cli_scheduler_address_gives_the_local_numbers(tmp_path):
    distributed = pytest.importorskip("distributed")
    args = ["montecarlo", "--vehicle", "alpha", "--samples", "1500", "--theta-deg", "150"]
    args += ["--payload", "270", "--seed", "5", "--quiet"]
    local, remote = tmp_path / "local.json", tmp_path / "dask.json"
    assert cli.main([*args, "--json", str(local)]) == 0
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=2, processes=False, protocol="tcp", dashboard_address=None
    ) as cluster:
        code = cli.main([*args, "--json", str(remote), "--scheduler", cluster.scheduler_address])
    assert code == 0
    a, b = json.loads(local.read_text()), json.loads(remote.read_text())
    assert a["per_theta"] == b["per_theta"] and a["sensitivity"] == b["sensitivity"]
    assert b["scheduler"].startswith("tcp://")

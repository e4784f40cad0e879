"""Stiffness identification: clean sweep, synthetic recovery, all-at-once, intervals, bad input."""

from __future__ import annotations

import json
import math
import time

import numpy as np
import pytest
from ladder_fast import cli, names
from ladder_fast.identify.identification import (
    ALL_AT_ONCE_PARAMS,
    RUN1_PARAMS,
    RUN2_PARAMS,
    IdentificationError,
    Problem,
    _run_de,
    _Space,
    identify,
    parse_bounds,
)
from ladder_fast.io.recording import Recording, SensorSettings, read_recording, write_recording
from ladder_fast.io.sensors import noise_levels, synthesize_recording
from ladder_fast.model import sim

NAMES = list(names.PARAM_NAMES)
#: Quick optimiser settings for the tests that are about something else than the search.
QUICK = {"maxiter": 8, "nm_maxfev": 150}


@pytest.fixture(scope="module")
def vehicle(shared_dir):
    return sim.load_vehicle(shared_dir / "vehicles" / "alpha.toml")


@pytest.fixture(scope="module")
def clean(shared_dir):
    return read_recording(shared_dir / "recordings" / "alpha_sweep_clean.json")


@pytest.fixture(scope="module")
def p_true(keys):
    return np.array(keys["alpha_sweep_clean"]["p_true"])


@pytest.fixture(scope="module")
def clean_result(clean, vehicle):
    """The paper's two-run identification of the clean sweep (seed 0), with its progress log."""
    log: list[tuple] = []
    started = time.perf_counter()
    result = identify(clean, vehicle, seed=0, progress=lambda *a: log.append(a))
    return result, log, time.perf_counter() - started


def test_clean_sweep_within_intervals_and_5_percent(clean_result, p_true):
    result, _, wall = clean_result
    assert result.identified == [n for n in NAMES if n != "kG"]
    assert result.fixed == ["kG"] and result.p["kG"] == p_true[NAMES.index("kG")]
    lines = []
    for name in result.identified:
        true = p_true[NAMES.index(name)]
        lo, hi = result.ci95[name]
        err = result.p[name] / true - 1
        z = math.log(result.p[name] / true) / result.std_rel[name]
        lines.append(f"{name}: {err:+.3%} (z {z:+.2f}, ci95 +-{(hi - lo) / 2 / true:.3%})")
        assert lo <= true <= hi, lines[-1]
    for name in ("kL", "kWR", "kWF"):
        assert abs(result.p[name] / p_true[NAMES.index(name)] - 1) < 0.05
    print(f"\ntwo-run on alpha_sweep_clean in {wall:.1f} s: " + "; ".join(lines))


def test_clean_sweep_fit_is_at_the_noise(clean_result, clean, vehicle):
    result, _, _ = clean_result
    levels = noise_levels(clean.sensors.with_vehicle_noise(vehicle.sensors))
    sigma = dict(zip(names.Y_NAMES, levels, strict=True))
    assert 0.95 < result.chi2_reduced < 1.05
    for key, mae in result.mae.items():
        # Gaussian noise: MAE = 0.8 sigma; the plate-weight floor reads almost exactly
        assert 0.4 * sigma[key] < mae < 0.9 * sigma[key], key
    print("\nMAE: " + ", ".join(f"{k} {v:.3g}" for k, v in result.mae.items()))


def test_runs_follow_the_paper(clean_result, p_true):
    result, log, _ = clean_result
    names = [r["name"] for r in result.runs]
    assert names == ["run1", "run2", "refine"]
    run1, run2, refine = result.runs
    assert run1["method"] == "differential_evolution" and run2["method"] == "nelder-mead"
    assert list(run1["params"]) == list(RUN1_PARAMS)
    assert list(run2["params"]) == list(RUN2_PARAMS)
    for run in result.runs:
        assert set(run) >= {"name", "method", "params", "evaluations", "wall_s"}
        assert run["evaluations"] > 0 and run["wall_s"] > 0
    # the whole population is one batched evaluation: evaluations = generations x population
    assert run1["evaluations"] % (10 * len(RUN1_PARAMS)) == 0
    assert [e[1] for e in log if e[0] == "run1"] == list(range(1, run1["generations"] + 1))
    # the paper's two runs alone already give kL, kWR, kWF within 5 %
    paper = {"kL": run1["params"]["kL"], **run2["params"]}
    for name in ("kL", "kWR", "kWF"):
        assert abs(paper[name] / p_true[NAMES.index(name)] - 1) < 0.05
    assert run2["cost"] < 0.01 * run1["cost"]  # Run 2 frees kT, kB: most of the misfit goes
    assert refine["evaluations"] <= 6


def test_json_contract(clean_result):
    result, _, _ = clean_result
    data = json.loads(json.dumps(result.to_json()))
    for key in ("p", "ci95", "fixed", "mae", "cost", "runs"):
        assert key in data
    assert list(data["p"]) == NAMES
    assert set(data["ci95"]) == set(ALL_AT_ONCE_PARAMS)
    assert all(lo < data["p"][k] < hi for k, (lo, hi) in data["ci95"].items())
    assert set(data["mae"]) == set(names.Y_NAMES)
    # simultaneous intervals are wider than the marginal ones, by 2.77 / 1.96 for 9 parameters
    lo, hi = data["ci95"]["kL"]
    mlo, mhi = data["ci95_marginal"]["kL"]
    assert math.log(hi / lo) / math.log(mhi / mlo) == pytest.approx(2.7729 / 1.96, rel=1e-3)


def test_differential_evolution_is_reproducible(clean, vehicle):
    problem = Problem(vehicle, [clean])
    space = _Space(RUN1_PARAMS, vehicle.nominal_p, vehicle.nominal_p, parse_bounds(vehicle))
    kw = {"popsize": 5, "maxiter": 3, "tol": 1e-3, "progress": None}
    a, _ = _run_de(problem, "run1", space, seed=7, **kw)
    b, _ = _run_de(problem, "run1", space, seed=7, **kw)
    c, _ = _run_de(problem, "run1", space, seed=8, **kw)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


# ---------------------------------------------------------------------------------------------
# Synthetic recordings made with the simulator and the sensor model

P_FACTORS = np.array([0.9, 1.0, 1.15, 0.85, 1.2, 0.9, 1.1, 0.8, 1.1, 0.9])


def synthetic_sweep(vehicle, p, seed=0, dt=0.6, offsets=None) -> Recording:
    """A sweep 0 -> 360 -> 0 deg at 2 deg/s logged every dt s (the scales' 1.2 s land on
    ticks), with the sensor model's noise and rounding; offsets {channel: value} added."""
    t = np.arange(0.0, 360.0 + dt / 2, dt)
    deg = np.where(t <= 180.0, 2.0 * t, 360.0 - 2.0 * (t - 180.0))
    poses = np.column_stack(
        [np.radians(deg), np.full(len(t), math.radians(55)), np.full(len(t), 29.0)]
        + [np.full(len(t), 180.0), np.zeros(len(t))]
    )
    y = sim.simulate_static(vehicle, poses, p).y.copy()
    for key, value in (offsets or {}).items():
        y[:, names.Y_NAMES.index(key)] += value
    sensors = SensorSettings.from_vehicle(vehicle.sensors, incl_log_period=dt)
    return synthesize_recording("synthetic_sweep", t, poses, y, sensors, rng=seed)


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory, vehicle, p_true):
    folder = tmp_path_factory.mktemp("synthetic")
    p = p_true * P_FACTORS
    rec = synthetic_sweep(vehicle, p, seed=3)
    path, _ = write_recording(rec, folder / "synthetic_sweep.csv.gz")
    return p, path, folder


def test_synthetic_recovery_through_the_cli(synthetic, shared_dir, capsys):
    p, path, folder = synthetic
    out = folder / "identified.json"
    vehicle_file = shared_dir / "vehicles" / "alpha.toml"
    args = ["identify", str(path), "--vehicle", str(vehicle_file), "--seed", "3"]
    code = cli.main(args + ["--json", str(out), "--plots", str(folder / "figs")])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    data = json.loads(out.read_text())
    for key in ("command", "version", "vehicle", "wall_s", "p", "ci95", "fixed", "mae", "cost"):
        assert key in data
    assert data["command"] == "identify" and data["fixed"] == ["kG"]
    for name, (lo, hi) in data["ci95"].items():
        true = p[NAMES.index(name)]
        assert lo <= true <= hi, (name, data["p"][name] / true - 1)
    for name in ("kL", "kWR", "kWF"):
        assert abs(data["p"][name] / p[NAMES.index(name)] - 1) < 0.01
    assert [r["name"] for r in data["runs"]] == ["run1", "run2", "refine"]
    assert (folder / "figs" / "synthetic_sweep_identified_outrigger_forces.png").is_file()
    assert (folder / "figs" / "synthetic_sweep_identified_psi.png").is_file()
    assert "kWF" in captured.out and "MAE" in captured.out


def test_all_at_once_reaches_the_same_optimum(synthetic, vehicle):
    p, path, _ = synthetic
    rec = read_recording(path)
    two = identify(rec, vehicle, **QUICK)
    one = identify(rec, vehicle, method="all-at-once", maxiter=20, popsize=6)
    assert [r["name"] for r in one.runs] == ["all-at-once", "refine"]
    assert list(one.runs[0]["params"]) == list(ALL_AT_ONCE_PARAMS)
    for name in ALL_AT_ONCE_PARAMS:
        z = math.log(one.p[name] / two.p[name]) / two.std_rel[name]
        assert abs(z) < 0.1, name  # the same maximum-likelihood point
        lo, hi = one.ci95[name]
        assert lo <= p[NAMES.index(name)] <= hi


def test_inclinometer_offsets_estimated_when_asked(vehicle, p_true):
    rec = synthetic_sweep(vehicle, p_true, seed=5, offsets={"psi2": 3e-4})
    plain = identify(rec, vehicle, **QUICK)
    assert plain.offsets is None
    assert plain.chi2_reduced > 1.3  # the offset shows as misfit by default
    fitted = identify(rec, vehicle, estimate_offsets=True, **QUICK)
    assert fitted.offsets[0]["psi2"] == pytest.approx(3e-4, abs=5e-6)
    assert max(abs(v) for k, v in fitted.offsets[0].items() if k != "psi2") < 5e-6
    assert fitted.chi2_reduced < 1.05
    for name, (lo, hi) in fitted.ci95.items():
        assert lo <= p_true[NAMES.index(name)] <= hi, name


# ---------------------------------------------------------------------------------------------
# Bad input


def _with(rec: Recording, data: np.ndarray, name: str, test: str = "sweep") -> Recording:
    return Recording(name=name, vehicle="alpha", test=test, sensors=rec.sensors, data=data)


def test_bad_input_table(clean, vehicle, shared_dir, synthetic):
    sparse = clean.data.copy()
    scale_cols = slice(6, 14)
    rows = np.flatnonzero(~np.isnan(sparse[:, 6]))
    sparse[np.delete(rows, np.s_[::10]), scale_cols] = np.nan  # a tenth of the scale samples
    cases = [
        ("too few samples", _with(clean, sparse, "sparse"), {}, "too few samples in channel"),
        (
            "not a full turn",
            _with(clean, clean.data[clean.theta < np.radians(270)], "part"),
            {},
            "does not cover a full turn",
        ),
        (
            "not a sweep",
            read_recording(shared_dir / "recordings" / "alpha_liftoff_p120.json"),
            {},
            "not a sweep recording",
        ),
        ("unknown bound", clean, {"bounds": {"kX": [1, 2]}}, "key 'kX': unknown parameter"),
        ("low > high", clean, {"bounds": {"kL": [3e7, 1e7]}}, "0 < low < high"),
        ("not a pair", clean, {"bounds": {"kL": 5}}, "expected [low, high]"),
        ("unknown method", clean, {"method": "three-run"}, "method must be one of"),
        (
            "bounds exclude the optimum",
            read_recording(synthetic[1]),
            {"bounds": {"kWF": [5e6, 1e7]}, **QUICK},
            "kWF = 5e+06 is pinned at its lower bound 5e+06 after the identification: the bounds "
            "exclude the optimum; widen the bounds of kWF",
        ),
    ]
    for label, rec, kw, expected in cases:
        with pytest.raises(IdentificationError) as err:
            identify(rec, vehicle, **kw)
        assert expected in str(err.value), (label, str(err.value))
        assert "\n" not in str(err.value)


def test_pinned_as_warning_when_asked(synthetic, vehicle):
    rec = read_recording(synthetic[1])  # kL = 0.9 x 2.08e7 = 1.87e7
    result = identify(rec, vehicle, bounds={"kL": [1e7, 1.7e7]}, on_bound="warn", **QUICK)
    assert result.p["kL"] == pytest.approx(1.7e7)
    assert any("kL" in w and "upper bound" in w for w in result.warnings)
    assert result.chi2_reduced > 2  # and the misfit says so too


def test_cli_bad_input_exit_2(shared_dir, tmp_path, capsys):
    liftoff = shared_dir / "recordings" / "alpha_liftoff_p120.json"
    assert cli.main(["identify", str(liftoff)]) == 2
    err = capsys.readouterr().err
    assert "alpha_liftoff_p120" in err and "not a sweep" in err and len(err.splitlines()) == 1
    clean = shared_dir / "recordings" / "alpha_sweep_clean.json"
    bounds = tmp_path / "b.json"
    bounds.write_text('{"kWF": [1e6, "x"]}')
    assert cli.main(["identify", str(clean), "--bounds", str(bounds)]) == 2
    err = capsys.readouterr().err
    assert str(bounds) in err and "kWF" in err
    assert cli.main(["identify", str(clean), "--bounds", str(tmp_path / "none.json")]) == 2
    assert "no such file" in capsys.readouterr().err

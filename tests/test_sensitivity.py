"""Scaled sensitivity analysis (paper sec. 3.3): FIM, eigen-parameters, rank, CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
from ladder_fast import cli, names
from ladder_fast.io.recording import read_recording
from ladder_fast.model import sim
from ladder_fast.model.sensitivity import (
    plot_eigenvalues,
    scaled_sensitivity,
    sensitivity_from_recording,
)


@pytest.fixture(scope="module")
def vehicle(shared_dir):
    return sim.load_vehicle(shared_dir / "vehicles" / "alpha.toml")


@pytest.fixture(scope="module")
def clean(shared_dir):
    return read_recording(shared_dir / "recordings" / "alpha_sweep_clean.json")


@pytest.fixture(scope="module")
def nominal(clean, vehicle):
    return sensitivity_from_recording(clean, vehicle)


def test_fim_is_the_scaled_sensitivity_product(clean, vehicle, nominal):
    poses = np.column_stack([clean.theta, clean.alpha, clean.L, clean.payload])
    sens = sim.static_sensitivity(vehicle, poses)
    y_max = np.abs(sens.y).max(axis=0)
    s = sens.dy_dp * vehicle.nominal_p[None, None, :] / y_max[None, :, None]  # eqs. 37, 40
    fim = np.einsum("nip,niq->pq", s, s)  # eq. 42
    np.testing.assert_allclose(nominal.fim, fim, rtol=1e-10, atol=1e-12 * fim.max())
    np.testing.assert_allclose(
        np.sort(np.linalg.eigvalsh(fim))[::-1], nominal.eigenvalues, rtol=1e-8
    )


def test_eigen_structure(nominal):
    lam = nominal.eigenvalues
    assert np.all(np.diff(lam) <= 0)  # descending
    v = nominal.eigenvectors
    np.testing.assert_allclose(v.T @ v, np.eye(10), atol=1e-10)
    np.testing.assert_allclose(nominal.fim @ v, v * lam[None, :], atol=1e-8 * lam[0])
    for k, (name, w) in enumerate(zip(nominal.eigen_parameter, nominal.eigen_weight, strict=True)):
        j = nominal.params.index(name)
        assert w == pytest.approx(np.abs(v[:, k]).max())
        assert v[j, k] == pytest.approx(w)  # sign: the dominant entry is positive
        assert 1 / np.sqrt(10) <= w <= 1.0


def test_ranking_on_the_identification_sweep(nominal):
    """What the model gives (nominal p, alpha_sweep_clean): the paper finds kG weakest by far
    and kL, kWF, kWR strongest. Here kG is weakest by more than three orders of magnitude,
    kL leads, kWF is third and kWR fifth (kT2 and kB3 come in between)."""
    lam = nominal.eigenvalues
    assert nominal.eigen_parameter[-1] == "kG"
    assert lam[-1] < 1e-3 * lam[-2]  # weakest by far
    assert nominal.eigen_parameter[0] == "kL"
    assert "kWF" in nominal.eigen_parameter[:3]
    assert "kWR" in nominal.eigen_parameter[:5]
    assert sorted(nominal.eigen_parameter) == sorted(nominal.params)  # one each here
    assert nominal.ranking() == nominal.eigen_parameter
    assert nominal.rank == 10 and nominal.identifiable


def test_identifiable_at_the_true_stiffness_too(clean, vehicle, keys):
    res = sensitivity_from_recording(clean, vehicle, keys["alpha_sweep_clean"]["p_true"], stride=4)
    assert res.identifiable and res.eigen_parameter[-1] == "kG"
    assert res.n_poses == len(range(0, len(clean), 4))


def test_rank_deficient_cases(vehicle):
    one_pose = np.array([[0.5, 0.9, 29.0, 180.0]])
    res = scaled_sensitivity(vehicle, one_pose, channels=["phi1", "psi1"])
    assert res.rank == 2 and not res.identifiable  # two outputs cannot fix ten parameters
    # only the front outrigger forces at a pose where the rear ones carry nothing:
    res = scaled_sensitivity(vehicle, one_pose, params=["kWR", "kWF"], channels=["FO_FR"])
    assert res.rank == 1 and not res.identifiable
    assert "NOT identifiable" in res.table()


def test_bad_arguments(vehicle):
    poses = np.array([[0.0, 0.9, 29.0, 180.0]])
    with pytest.raises(ValueError, match="unknown parameter"):
        scaled_sensitivity(vehicle, poses, params=["kX"])
    with pytest.raises(ValueError, match="unknown channel"):
        scaled_sensitivity(vehicle, poses, channels=["FO_XX"])
    with pytest.raises(ValueError, match="shape"):
        scaled_sensitivity(vehicle, np.zeros((0, 4)))


def test_table_and_plot(nominal, tmp_path):
    text = nominal.table()
    assert text.splitlines()[1].split()[:3] == ["1", f"{nominal.eigenvalues[0]:.4e}", "kL"]
    assert "rank 10 of 10" in text and "locally identifiable" in text
    path = plot_eigenvalues(nominal, tmp_path / "eig.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_json(shared_dir, tmp_path, capsys):
    out = tmp_path / "sens.json"
    rec = shared_dir / "recordings" / "alpha_sweep_clean.json"
    code = cli.main(
        ["sensitivity", str(rec), "--json", str(out), "--plots", str(tmp_path), "--stride", "3"]
    )
    assert code == 0, capsys.readouterr().err
    data = json.loads(out.read_text())
    for key in ("eigenvalues", "eigen_parameter", "eigen_weight", "rank", "identifiable"):
        assert key in data
    for key in ("command", "version", "vehicle", "wall_s"):
        assert key in data
    assert data["command"] == "sensitivity" and data["vehicle"] == "alpha"
    assert len(data["eigenvalues"]) == 10 and data["eigen_parameter"][-1] == "kG"
    assert data["identifiable"] is True and data["rank"] == 10
    assert (tmp_path / "alpha_sweep_clean_sensitivity_eigenvalues.png").is_file()
    assert "kG" in capsys.readouterr().out


def test_cli_params_file(shared_dir, tmp_path, keys, capsys):
    params = tmp_path / "p.json"
    p_true = keys["alpha_sweep_clean"]["p_true"]
    params.write_text(json.dumps({"p": dict(zip(names.PARAM_NAMES, p_true, strict=True))}))
    out = tmp_path / "s.json"
    rec = shared_dir / "recordings" / "alpha_sweep_clean.json"
    args = ["sensitivity", str(rec), "--params", str(params), "--json", str(out), "--stride", "6"]
    assert cli.main(args) == 0
    data = json.loads(out.read_text())
    assert data["p"]["kT1"] == pytest.approx(p_true[2])
    assert cli.main(["sensitivity", str(rec), "--stride", "0"]) == 2
    assert "--stride 0" in capsys.readouterr().err

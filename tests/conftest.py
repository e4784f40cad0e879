"""Shared fixtures: the shared data folder, its recordings, and a stand-in for the simulator."""

from __future__ import annotations

import json
import os
import sys
import tomllib
import types
from pathlib import Path

import numpy as np
import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]


def shared_path() -> Path:
    """LADDER_SHARED, else ../shared beside the repository."""
    env = os.environ.get("LADDER_SHARED")
    return Path(env) if env else REPO_ROOT.parent / "shared"


def shared_recording_paths() -> list[Path]:
    folder = shared_path() / "recordings"
    if not folder.is_dir():
        return []
    return sorted(p for p in folder.glob("*.json") if p.name != "KEYS.json")


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    """The shared folder (spec, vehicles, recordings, conformance); skips the test if absent."""
    d = shared_path()
    if not (d / "recordings").is_dir():
        pytest.skip(f"shared folder not found at {d} (set LADDER_SHARED)")
    return d


@pytest.fixture(scope="session")
def keys(shared_dir: Path) -> dict:
    """The truth behind the shared recordings (tests only, never package code)."""
    return json.loads((shared_dir / "recordings" / "KEYS.json").read_text())


def pytest_generate_tests(metafunc: pytest.Metafunc) -> None:
    if "shared_recording_path" in metafunc.fixturenames:
        paths = shared_recording_paths()
        if paths:
            metafunc.parametrize("shared_recording_path", paths, ids=[p.stem for p in paths])
        else:
            metafunc.parametrize(
                "shared_recording_path",
                [pytest.param(None, marks=pytest.mark.skip(reason="no shared recordings"))],
            )


# ---------------------------------------------------------------------------------------------
# A stand-in for ladder_fast.sim, so the command line can be tested without the native module.

PARAM_NAMES = ["kL", "kG", "kT1", "kT2", "kT3", "kB1", "kB2", "kB3", "kWR", "kWF"]
Y_NAMES = [
    "FO_RR", "FO_RL", "FO_FR", "FO_FL", "FW_RR", "FW_RL", "FW_FR", "FW_FL",
    "phi1", "phi2", "phi3", "phi4", "psi1", "psi2", "psi3", "psi4",
]  # fmt: skip
Q_NAMES = [
    "dbeta_RR", "dbeta_RL", "dbeta_FR", "dbeta_FL", "phi1", "phi2", "phi3", "phi4",
    "psi1", "psi2", "psi3", "psi4", "z1",
]  # fmt: skip


def fake_outputs(poses: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Made-up but smooth outputs: each outrigger unloads when the ladder swings away from it."""
    theta = np.asarray(poses)[:, 0]
    y = np.zeros((len(theta), 16))
    corners = np.array([3 * np.pi / 4, -3 * np.pi / 4, np.pi / 4, -np.pi / 4])  # RR RL FR FL
    y[:, :4] = np.maximum(0.0, 20000.0 + 30000.0 * np.cos(theta[:, None] + corners))
    y[:, 4:8] = 15000.0 + 2000.0 * np.sin(theta)[:, None]
    y[:, 8:] = 1e-3 * np.sin(theta)[:, None] * (3.2e7 / p[2])
    return y


class FakeSim(types.ModuleType):
    """The API the command line expects from ladder_fast.sim; `outputs` can be replaced."""

    PARAM_NAMES = PARAM_NAMES
    Y_NAMES = Y_NAMES
    Q_NAMES = Q_NAMES

    def __init__(self) -> None:
        super().__init__("ladder_fast.sim")
        self.outputs = fake_outputs
        self.calls: list[tuple[str, dict]] = []

    def load_vehicle(self, path):
        path = Path(path)
        try:
            doc = tomllib.loads(path.read_text())
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"{path}: not valid TOML: {exc}") from None
        s = doc["stiffness"]
        p = [s["kL"], s["kG"], *s["kT"], *s["kB"], s["kWR"], s["kWF"]]
        return types.SimpleNamespace(
            name=doc["name"],
            nominal_p=np.array(p, dtype=float),
            sensors=dict(doc["sensors"]),
            ladder=dict(doc["ladder"]),
            path=path,
        )

    def poses_from_recording(self, rec):
        return rec.pose.copy()

    def simulate_static(self, vehicle, poses, p=None):
        p = vehicle.nominal_p if p is None else np.asarray(p)
        self.calls.append(("static", {"n": len(poses), "p": p}))
        y = self.outputs(np.asarray(poses), p)
        return types.SimpleNamespace(y=y, q=np.zeros((len(y), 13)), contact=y[:, :4] > 0)

    def simulate_dynamic(self, vehicle, t, poses, t_out=None, p=None):
        p = vehicle.nominal_p if p is None else np.asarray(p)
        self.calls.append(("dynamic", {"n": len(t), "p": p}))
        t_out = np.asarray(t if t_out is None else t_out, dtype=float)
        idx = np.clip(np.searchsorted(np.asarray(t), t_out, side="right") - 1, 0, len(t) - 1)
        y = self.outputs(np.asarray(poses)[idx], p)
        events = [{"t": float(t_out[-1]) / 2, "outrigger": 3, "kind": "liftoff"}]
        return types.SimpleNamespace(t=t_out, y=y, q=np.zeros((len(y), 13)), events=events)


@pytest.fixture
def fake_sim(monkeypatch: pytest.MonkeyPatch) -> FakeSim:
    """Install the stand-in as ladder_fast.sim for the duration of a test."""
    import ladder_fast

    fake = FakeSim()
    monkeypatch.setitem(sys.modules, "ladder_fast.sim", fake)
    monkeypatch.setattr(ladder_fast, "sim", fake, raising=False)
    return fake

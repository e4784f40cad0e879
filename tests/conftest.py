"""Shared fixtures: the shared data folder and its recordings."""

from __future__ import annotations

import json
import os
from pathlib import Path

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

"""Shared fixtures: the test data (the repository's copy of the shared folder), its recordings."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
# The conformance vectors, the reference vehicle and the recordings (with KEYS.json), copied from
# the shared folder so that the suite runs on a clone with nothing beside it;
# tests/test_data_copy.py checks the copy byte for byte against ../shared when that is there.
TEST_DATA = REPO_ROOT / "tests" / "data"


def upstream_shared() -> Path | None:
    """The shared folder the copy came from: LADDER_SHARED, else ../shared; None if absent."""
    env = os.environ.get("LADDER_SHARED")
    d = Path(env) if env else REPO_ROOT.parent / "shared"
    return d if (d / "recordings").is_dir() else None


def shared_recording_paths() -> list[Path]:
    folder = TEST_DATA / "recordings"
    return sorted(p for p in folder.glob("*.json") if p.name != "KEYS.json")


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    """The test data folder (the shared folder's layout: conformance, vehicles, recordings)."""
    return TEST_DATA


@pytest.fixture(scope="session")
def keys(shared_dir: Path) -> dict:
    """The truth behind the shared recordings (tests only, never package code)."""
    return json.loads((shared_dir / "recordings" / "KEYS.json").read_text())


def pytest_generate_tests(metafunc: pytest.Metafunc) -> None:
    if "shared_recording_path" in metafunc.fixturenames:
        paths = shared_recording_paths()
        metafunc.parametrize("shared_recording_path", paths, ids=[p.stem for p in paths])

"""The repository's test data is a faithful copy of the shared folder (when that is there)."""

from __future__ import annotations

import pytest
from conftest import TEST_DATA, upstream_shared

SUBFOLDERS = ("conformance", "vehicles", "recordings")


def test_test_data_is_complete():
    # what the suite needs, present in the clone itself: no test may skip for missing data
    for sub in SUBFOLDERS:
        assert (TEST_DATA / sub).is_dir(), sub
    assert (TEST_DATA / "vehicles" / "alpha.toml").is_file()
    assert (TEST_DATA / "recordings" / "KEYS.json").is_file()
    assert len(list((TEST_DATA / "recordings").glob("*.csv.gz"))) >= 10


def test_copy_matches_shared_byte_for_byte():
    shared = upstream_shared()
    if shared is None:
        pytest.skip("no ../shared beside the clone (nor LADDER_SHARED): nothing to compare against")
    for sub in SUBFOLDERS:
        ours = {p.relative_to(TEST_DATA / sub) for p in (TEST_DATA / sub).rglob("*") if p.is_file()}
        theirs = {p.relative_to(shared / sub) for p in (shared / sub).rglob("*") if p.is_file()}
        assert ours == theirs, f"{sub}: files differ: {sorted(ours ^ theirs)}"
        for rel in sorted(ours):
            assert (TEST_DATA / sub / rel).read_bytes() == (shared / sub / rel).read_bytes(), (
                f"tests/data/{sub}/{rel} differs from {shared / sub / rel}"
            )

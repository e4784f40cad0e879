#!/usr/bin/env bash
# The test command of README.md: the Rust tests of the core crates, then pytest on the
# installed package. Needs ../shared beside the clone (or LADDER_SHARED) for the conformance data.
set -euo pipefail
cd "$(dirname "$0")/.."
export LADDER_SHARED="${LADDER_SHARED:-$(cd .. && pwd)/shared}"
cargo test --release -p ladder-eom -p ladder-core
python -m pytest -q tests

#!/usr/bin/env bash
# The test command of README.md: the Rust tests of the crates (the binding's embed Python and
# import ladder_fast.errors from python/), then pytest on the installed package.
# Self-contained: the data the tests need is in tests/data.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo test --release -p ladder-eom -p ladder-core -p ladder-py
python -m pytest -q tests

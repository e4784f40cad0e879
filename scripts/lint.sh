#!/usr/bin/env bash
# What CI checks besides the tests: formatting, clippy, ruff, the generated code, the stub and
# the package's types (mypy).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo fmt --all --check
cargo clippy --workspace --all-targets -- -D warnings
ruff check python tests benches rust/ladder-eom/generator
ruff format --check python tests benches rust/ladder-eom/generator
if python -c "import casadi" 2>/dev/null; then
  python rust/ladder-eom/generator/generate.py --check
else
  echo "casadi not installed: generated-code check skipped"
fi
python -m mypy.stubtest ladder_fast._core --allowlist .ci/stubtest-allowlist.txt
python -m mypy  # the package, at the level of pyproject.toml [tool.mypy]

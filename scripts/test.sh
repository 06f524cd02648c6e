#!/usr/bin/env bash
# The test command (README, CI): style checks first (fast), then the environment, the Rust
# tests and the Python tests. Extra arguments go to pytest.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

step() { printf '\n== %s\n' "$*"; }

step "cargo fmt --check"
cargo fmt --all --check

step "environment (.venv)"
bash scripts/setup.sh --no-wheel

step "ruff check"
.venv/bin/ruff check .

step "ruff format --check"
.venv/bin/ruff format --check .

step "cargo clippy"
cargo clippy --workspace --all-targets -- -D warnings

step "build and install the meshtag wheel"
bash scripts/setup.sh

step "cargo test --release"
cargo test --release --workspace

# Last, so that pytest's summary closes the output.
step "pytest (after ${SECONDS}s)"
.venv/bin/python -m pytest tests/ "$@"

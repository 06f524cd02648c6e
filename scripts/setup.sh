#!/usr/bin/env bash
# Sets up the development environment from a machine with only the Rust toolchain and
# python3 + pip:
#   1. .venv (at the repo root) with requirements-dev.txt installed;
#   2. the meshtag abi3 wheel built in release mode (Cargo profile `dist`: release with fat LTO)
#      with maturin into dist/, installed into .venv
#      (force-reinstalled, so a changed core is always picked up).
# Idempotent; quick when already set up (requirements are reinstalled only when the file
# changes, cargo rebuilds only what changed).
#   --no-wheel   only step 1 (enough for ruff)
# PYTHON picks the interpreter that creates .venv (default python3).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

wheel=yes
for arg in "$@"; do
    case "$arg" in
        --no-wheel) wheel=no ;;
        *) echo "setup.sh: unknown option $arg" >&2; exit 2 ;;
    esac
done

venv=.venv
py="$venv/bin/python"
if [[ ! -x "$py" ]]; then
    echo "setup: creating $venv"
    "${PYTHON:-python3}" -m venv "$venv"
fi

stamp="$venv/.requirements-dev.sha256"
want="$(sha256sum requirements-dev.txt | cut -d' ' -f1)"
if [[ ! -f "$stamp" || "$(cat "$stamp")" != "$want" ]]; then
    echo "setup: installing requirements-dev.txt"
    "$py" -m pip install --disable-pip-version-check --quiet -r requirements-dev.txt
    echo "$want" >"$stamp"
fi

[[ "$wheel" == yes ]] || exit 0

# A target directory of its own: maturin builds pyo3 with other environment variables than a
# plain `cargo test`, and sharing target/ would make each rebuild the other's pyo3.
echo "setup: building the meshtag wheel (profile dist: release with fat LTO)"
rm -f dist/meshtag-*.whl
"$venv/bin/maturin" build --profile dist --quiet \
    --manifest-path rust/meshtag-py/Cargo.toml \
    --target-dir target/wheel \
    --interpreter "$py" \
    --out dist
shopt -s nullglob
wheels=(dist/meshtag-*-cp311-abi3-*.whl)
if [[ ${#wheels[@]} -ne 1 ]]; then
    echo "setup: expected one cp311-abi3 wheel in dist/, found: $(ls dist)" >&2
    exit 1
fi
"$py" -m pip install --disable-pip-version-check --quiet --no-deps --force-reinstall "${wheels[0]}"
echo "setup: installed ${wheels[0]}"

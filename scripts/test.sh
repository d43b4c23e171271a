#!/usr/bin/env bash
# Every test of albedo on a bare machine. Installs what the tests need that
# cargo does not bring: Debian's Chromium for the browser tests of
# `albedo view`, and a virtual environment (.venv) with maturin, pytest and
# numpy (and dask[distributed] for the cluster tests, which start a real
# LocalCluster) into which the Python package is built (`pip install ./python`).
# Then runs the Rust tests (unit, integration, the CLI's end-to-end and
# browser tests: `cargo test --workspace`) and the Python tests (pytest).
set -euo pipefail
cd "$(dirname "$0")/.."

as_root() {
  if [ "$(id -u)" = 0 ]; then "$@"; else sudo "$@"; fi
}

if [ -z "${ALBEDO_CHROMIUM:-}" ] && ! command -v chromium > /dev/null 2>&1; then
  echo "test.sh: installing Chromium for the browser tests (apt-get install chromium)"
  as_root apt-get update -qq
  as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium > /dev/null
fi

if [ ! -x .venv/bin/python ]; then
  echo "test.sh: creating .venv for the Python tests"
  python3 -m venv .venv
fi
.venv/bin/pip install -q --disable-pip-version-check maturin pytest numpy "dask[distributed]"
echo "test.sh: building the Python package (pip install ./python)"
.venv/bin/pip install -q --disable-pip-version-check ./python

cargo test --workspace

# The Python tests compare with the CLI binary cargo test just built.
ALBEDO_BIN="$PWD/target/debug/albedo" .venv/bin/python -m pytest -q python/tests

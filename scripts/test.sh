#!/usr/bin/env bash
# Every test of albedo on a bare machine: installs what the tests need that
# cargo does not bring (Debian's Chromium for the browser tests of
# `albedo view`), then runs the Rust tests (unit, integration, the CLI's
# end-to-end and browser tests) with `cargo test --workspace`.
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

cargo test --workspace

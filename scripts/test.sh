#!/usr/bin/env bash
# One command for the tests on a fresh Debian 12 machine: installs missing packages,
# builds, runs every test.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install_deps.sh
scripts/build.sh
ctest --test-dir "${BUILD_DIR:-build}" --output-on-failure -j "$(nproc)"

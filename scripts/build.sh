#!/usr/bin/env bash
# Configures and builds pina_ceres into ${BUILD_DIR:-build} (Release).
set -euo pipefail
cd "$(dirname "$0")/.."
build_dir=${BUILD_DIR:-build}
cmake -S . -B "$build_dir" -DCMAKE_BUILD_TYPE=Release ${PINA_CMAKE_ARGS:-}
cmake --build "$build_dir" -j "$(nproc)"

#!/usr/bin/env bash
# Configures and builds the product in ./build (RelWithDebInfo). Extra arguments
# go to CMake's configure step, e.g. -DLF_SANITIZE=address.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=${BUILD_DIR:-build}
JOBS=${JOBS:-$(nproc)}
cmake -S . -B "$BUILD_DIR" -DCMAKE_BUILD_TYPE=${BUILD_TYPE:-RelWithDebInfo} "$@" >"${BUILD_DIR}.configure.log" 2>&1 \
  || { cat "${BUILD_DIR}.configure.log"; exit 1; }
cmake --build "$BUILD_DIR" -j "$JOBS"

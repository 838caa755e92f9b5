#!/usr/bin/env bash
# The whole test suite: install what is missing, build, run every test (CTest, 2 jobs).
# GPU tests skip themselves where no CUDA device is present.
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
ensure_packages
build_project
cd "$BUILD_DIR"
log "running the test suite"
ctest --output-on-failure -j "$JOBS" --timeout 900

#!/usr/bin/env bash
# The test suite under AddressSanitizer and UndefinedBehaviorSanitizer: a separate build folder
# (build-asan, Debug with -O1, -fsanitize=address,undefined, RGBDFLOW_NO_MULTIVERSIONING: the
# target_clones resolvers of the per-pixel kernels crash under ASan at plugin load), then CTest.
#
#   scripts/sanitize.sh                  build everything, run the whole suite but the tests
#                                        labelled realtime (below)
#   scripts/sanitize.sh -R 'core|e2e'    extra arguments go to ctest (a subset)
#   scripts/sanitize.sh -L realtime      the realtime tests alone
#   RGBDFLOW_COMPONENTS="core;tests/core" scripts/sanitize.sh   build a subset of the tree
#
# Any sanitizer report fails its test (halt_on_error). TBB's own worker threads are not
# instrumented; LeakSanitizer is on. The GPU suites skip themselves without a device. Tests
# labelled realtime (the distributed rig's edges at 30 Hz, the live view's rate of poses) expect
# rates this build, several times slower, does not reach: they are left out unless the
# arguments name labels (-L); run that way they fail on their rates, and their processes' logs
# are what to read for reports. Tests of memory growth and allocation counts skip themselves,
# and waits stretch (tests/support/sanitizers.hpp).
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
ensure_packages

ASAN_BUILD="${RGBDFLOW_ASAN_BUILD_DIR:-$RGBDFLOW_ROOT/build-asan}"
# -fno-sanitize=vptr: the vptr check fires inside oneTBB's flow-graph task code (a task
# destroyed through graph_task::destruct_and_deallocate, its vtable in Debian's uninstrumented
# libtbb) on the first tick of any graph, and with -fno-sanitize-recover a report cannot be
# suppressed at run time; every other UBSan check stays on.
flags="-O1 -g -fno-omit-frame-pointer -fsanitize=address,undefined -fno-sanitize=vptr -fno-sanitize-recover=undefined -DRGBDFLOW_NO_MULTIVERSIONING"
if [ ! -f "$ASAN_BUILD/build.ninja" ]; then
  log "configuring $ASAN_BUILD (ASan + UBSan)"
  cmake -S "$RGBDFLOW_ROOT" -B "$ASAN_BUILD" -G Ninja -DCMAKE_BUILD_TYPE=Debug \
    -DCMAKE_C_FLAGS="$flags" -DCMAKE_CXX_FLAGS="$flags" -DCMAKE_CUDA_FLAGS="-DRGBDFLOW_NO_MULTIVERSIONING" \
    -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined" -DCMAKE_SHARED_LINKER_FLAGS="-fsanitize=address,undefined" \
    -DCMAKE_MODULE_LINKER_FLAGS="-fsanitize=address,undefined" \
    -DRGBDFLOW_BUILD_BENCHMARKS=OFF -DRGBDFLOW_WITH_CUDA=OFF \
    -DRGBDFLOW_COMPONENTS="${RGBDFLOW_COMPONENTS:-all}" >/dev/null
fi
log "building $ASAN_BUILD (${JOBS} jobs)"
cmake --build "$ASAN_BUILD" -j "$JOBS"
export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:halt_on_error=1:abort_on_error=1:detect_stack_use_after_return=0}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"
cd "$ASAN_BUILD"
log "running the test suite under ASan + UBSan"
labels=(-LE realtime)
for a in "$@"; do case "$a" in -L | -LE | --label-regex | --label-exclude) labels=() ;; esac; done
ctest --output-on-failure -j "$JOBS" --timeout 1800 "${labels[@]}" "$@"

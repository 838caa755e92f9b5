#!/usr/bin/env bash
# libFuzzer targets of tests/fuzz: build them (clang, address + undefined sanitizers,
# RGBDFLOW_NO_MULTIVERSIONING, separate build folder build-fuzz) and run each for a while.
#
#   scripts/fuzz.sh [SECONDS] [TARGET...]   run each target SECONDS (default 600) on a copy of its
#                                           seed corpus (tests/fuzz/corpus/<target>)
#   scripts/fuzz.sh --replay [TARGET...]    only replay the seed corpus (a few seconds; CI)
#
# Targets: fuzz_graph fuzz_rig fuzz_recording fuzz_tum fuzz_filter_replay. A finding (crash,
# sanitizer report, uncaught exception, timeout) stops that target and leaves the input as
# build-fuzz/findings/TARGET/crash-* (or timeout-*, leak-*); replay it with
#   build-fuzz/tests/fuzz/TARGET FILE
# New inputs that grew coverage stay in build-fuzz/corpus/TARGET (not in the repository).
# Environment: RGBDFLOW_FUZZ_BUILD_DIR (default build-fuzz), RGBDFLOW_JOBS (default 2),
# CLANG (default clang++; Debian's clang 14 has libFuzzer).
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"

FUZZ_BUILD="${RGBDFLOW_FUZZ_BUILD_DIR:-$RGBDFLOW_ROOT/build-fuzz}"
ALL=(fuzz_graph fuzz_rig fuzz_recording fuzz_tum fuzz_filter_replay)
replay=0
seconds=600
if [ "${1:-}" = "--replay" ]; then replay=1; shift; elif [[ "${1:-}" =~ ^[0-9]+$ ]]; then seconds=$1; shift; fi
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=("${ALL[@]}")

# ccache off for this build: a clang + sanitizer compile was once served a broken cached result
# here ("<built-in>: source file is not valid UTF-8"); the fuzz build is small.
export CCACHE_DISABLE="${CCACHE_DISABLE:-1}"
CXX_BIN="${CLANG:-clang++}"
command -v "$CXX_BIN" >/dev/null || { log "$CXX_BIN not found (apt-get install clang)"; exit 1; }
CC_BIN="${CXX_BIN/clang++/clang}"
flags="-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g -DRGBDFLOW_NO_MULTIVERSIONING"
if [ ! -f "$FUZZ_BUILD/build.ninja" ]; then
  log "configuring $FUZZ_BUILD ($CXX_BIN, fuzzer + ASan + UBSan)"
  cmake -S "$RGBDFLOW_ROOT" -B "$FUZZ_BUILD" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCMAKE_C_COMPILER="$CC_BIN" -DCMAKE_CXX_COMPILER="$CXX_BIN" \
    -DCMAKE_C_FLAGS="$flags" -DCMAKE_CXX_FLAGS="$flags" \
    -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined" -DCMAKE_SHARED_LINKER_FLAGS="-fsanitize=address,undefined" \
    -DRGBDFLOW_BUILD_FUZZERS=ON -DRGBDFLOW_BUILD_BENCHMARKS=OFF -DRGBDFLOW_WITH_CUDA=OFF -DRGBDFLOW_WITH_DDS=OFF \
    -DRGBDFLOW_WITH_FREENECT=OFF -DRGBDFLOW_COMPONENTS="core;plugins/depth;plugins/capture;plugins/filters;tests/fuzz" >/dev/null
fi
log "building ${targets[*]}"
cmake --build "$FUZZ_BUILD" -j "$JOBS" --target "${targets[@]}"

export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"
status=0
for t in "${targets[@]}"; do
  seeds="$RGBDFLOW_ROOT/tests/fuzz/corpus/$t"
  bin="$FUZZ_BUILD/tests/fuzz/$t"
  if [ "$replay" = 1 ]; then
    log "$t: replaying $(ls "$seeds" | wc -l) seed inputs"
    "$bin" -runs=0 "$seeds" 2>&1 | tail -n 2 || status=1
    continue
  fi
  corpus="$FUZZ_BUILD/corpus/$t"
  findings="$FUZZ_BUILD/findings/$t"
  mkdir -p "$corpus" "$findings"
  cp -n "$seeds"/* "$corpus"/ 2>/dev/null || true
  log "$t: fuzzing for $seconds s (corpus $corpus)"
  if ! "$bin" -max_total_time="$seconds" -max_len=8192 -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
      -artifact_prefix="$findings/" "$corpus" >"$findings/log.txt" 2>&1; then
    status=1
    log "$t: FINDING, see $findings/log.txt and $findings/"
  fi
  grep -E "^stat::number_of_executed_units|^stat::new_units_added|Done [0-9]+ runs" "$findings/log.txt" | sed "s/^/  $t: /" >&2 || true
done
exit $status

#!/usr/bin/env bash
# Installs rgbdflow from the build tree into a temporary prefix, builds the example stage of
# examples/out_of_tree_stage against the installed package (find_package(rgbdflow)), and runs it
# in its own unit test (the SDK's StageRunner) and in a graph with the installed CLI.
# Arguments: SOURCE_DIR BUILD_DIR.
set -euo pipefail
src="$1"; build="$2"
tmp="$(mktemp -d)"; trap 'rm -rf "$tmp"' EXIT
cmake --install "$build" --prefix "$tmp/prefix" >/dev/null
# The build's own compiler and linker flags (empty in a normal build; -fsanitize=... in
# scripts/sanitize.sh's, whose instrumented SDK an uninstrumented test program cannot load).
cache_value() { sed -n "s/^$1:[A-Z]*=//p" "$build/CMakeCache.txt"; }
cmake -S "$src/examples/out_of_tree_stage" -B "$tmp/example" -G Ninja -DCMAKE_BUILD_TYPE=Release \
      -DCMAKE_PREFIX_PATH="$tmp/prefix" -DCMAKE_CXX_FLAGS="$(cache_value CMAKE_CXX_FLAGS)" \
      -DCMAKE_EXE_LINKER_FLAGS="$(cache_value CMAKE_EXE_LINKER_FLAGS)" \
      -DCMAKE_SHARED_LINKER_FLAGS="$(cache_value CMAKE_SHARED_LINKER_FLAGS)" \
      -DCMAKE_MODULE_LINKER_FLAGS="$(cache_value CMAKE_MODULE_LINKER_FLAGS)" >/dev/null
cmake --build "$tmp/example" >/dev/null
# The stage's unit test on the installed SDK's StageRunner.
mkdir -p "$tmp/unit"
"$tmp/example/valid_pixels_test" "$tmp/example" "$tmp/unit"
cp "$src/examples/out_of_tree_stage/graph.json" "$tmp/graph.json"
cp "$src/graphs/rigs/single.json" "$tmp/rig.json"
# The installed CLI finds the installed plugins by itself; the example comes from --plugin-dir.
"$tmp/prefix/bin/rgbdflow" --plugin-dir "$tmp/example" plugins example | grep -q "example.valid_pixels"
"$tmp/prefix/bin/rgbdflow" --plugin-dir "$tmp/example" run "$tmp/graph.json" --out "$tmp/out" -q
csv="$tmp/out/valid_pixels_k0.csv"
lines=$(wc -l < "$csv")
[ "$lines" -eq 6 ] || { echo "expected a header and 5 rows in $csv, got $lines lines"; cat "$csv"; exit 1; }
# Every simulated frame of the single-camera rig has most pixels valid (room walls in range).
awk -F, 'NR > 1 && ($4 < 0.5 || $4 > 1.0) { print "implausible valid fraction: " $0; bad = 1 } END { exit bad }' "$csv"
echo "out-of-tree plugin: ok"

#!/usr/bin/env bash
# Runs ON the GPU machine, from the repo root, with bundle/ made by scripts/gpu-bundle.sh:
# nvidia-smi, the GPU tests (gtest, $OUT/gpu-tests.log) and the benchmark ($OUT/gpu-bench.log),
# then a short summary. Exit status: that of the tests.
#   scripts/gpu-check.sh [seconds per benchmark row, default 2]
set -uo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
bundle="$root/bundle"
out="${OUT:-$root/out/gpu-check}"
mkdir -p "$out"
[[ -x "$bundle/run.sh" ]] || { echo "no $bundle/run.sh: run scripts/gpu-bundle.sh first (and carry bundle/)" >&2; exit 2; }

nvidia-smi > "$out/nvidia-smi.log" 2>&1 || echo "nvidia-smi failed" >> "$out/nvidia-smi.log"
head -15 "$out/nvidia-smi.log"

export LD_LIBRARY_PATH="$bundle/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
export RGBDFLOW_TEST_PLUGIN_DIR="$bundle/plugins"
status=0
{
  "$bundle/bin/rgbdflow_cuda_test" --gtest_color=no || status=$?
  "$bundle/bin/rgbdflow_cuda_stages_test" --gtest_color=no || status=$?
} > "$out/gpu-tests.log" 2>&1
"$bundle/bin/rgbdflow_bench_cuda" "${1:-2}" > "$out/gpu-bench.log" 2>&1 || echo "benchmark failed: $?" >> "$out/gpu-bench.log"

# The five-camera graph with CPU and with GPU per-pixel stages: the tracking results must be equal.
graph_status=0
if [[ -x "$bundle/bin/rgbdflow" ]]; then
  {
    for g in five_kinect five_kinect_gpu; do
      "$bundle/bin/rgbdflow" --plugin-dir "$bundle/plugins" run "graphs/$g.json" --frames "${GRAPH_FRAMES:-300}" \
        -q --out "$out/$g" 2>&1 | grep -E "error" || true
      grep -h '"ticks_per_second"' "$out/$g/stats.json" || true
    done
    for f in fused.tum ground_truth.tum accuracy_rf.json accuracy_kf.json accuracy_raw.json; do
      if cmp -s "$out/five_kinect/$f" "$out/five_kinect_gpu/$f"; then echo "identical: $f"; else echo "DIFFERENT: $f"; graph_status=1; fi
    done
  } > "$out/gpu-graph.log" 2>&1
  rm -rf "$out/five_kinect" "$out/five_kinect_gpu"
fi

echo
echo "== five_kinect vs five_kinect_gpu ($out/gpu-graph.log)"
cat "$out/gpu-graph.log" 2>/dev/null
echo
echo "== tests ($out/gpu-tests.log): exit $(( status | graph_status ))"
grep -E '^\[ *(PASSED|FAILED|SKIPPED) *\] [0-9]+ tests?' "$out/gpu-tests.log"
grep -E '^\[  FAILED  \] [A-Za-z]' "$out/gpu-tests.log" | sort -u | head -20
echo
echo "== benchmark ($out/gpu-bench.log)"
cat "$out/gpu-bench.log"
exit $(( status | graph_status ))

#!/usr/bin/env bash
# The main job: install what is missing, build, and run the five-camera graph on the built-in
# simulator. Results (fused.tum, ground_truth.tum, trajectory.csv, fused_covariance.txt, accuracy
# tables, plots, stats.json) go to out/.
# Extra arguments go to `rgbdflow run`, e.g. scripts/demo.sh --frames 300.
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
ensure_packages
# Only what the main job runs: the first result comes before the test suites are built.
BUILD_TARGET=rgbdflow_runtime build_project
cd "$RGBDFLOW_ROOT"
log "running graphs/five_kinect.json -> out/"
"$BUILD_DIR/apps/rgbdflow" run graphs/five_kinect.json --out out "$@"
echo
[ -f out/accuracy_rf.md ] && cat out/accuracy_rf.md
echo
log "done: see out/ (accuracy_*.md, fused.tum, trajectory.csv, fused_covariance.txt, trajectory_top.png, error_per_axis.png, stats.json)"

#!/usr/bin/env bash
# The fixture of the calibrate-rig suite: the calibration graph once, into DIR (the command's
# output in DIR/calibrate.log). Usage: calibrate_rig_setup.sh SOURCE_DIR RGBDFLOW DIR
set -euo pipefail
src=$1 cli=$2 dir=$3
rm -rf "$dir"
mkdir -p "$dir"
cd "$src"
rc=0
"$cli" calibrate-rig -q --graph graphs/calibrate_rig.json --world reference --work-dir "$dir/obs" \
  --out "$dir/lab5_calibrated.json" >"$dir/calibrate.log" 2>&1 || rc=$?
cat "$dir/calibrate.log"
exit "$rc"

#!/usr/bin/env bash
# ctest dds.decode_pose_foxglove: CAPTURE_EXE SOURCE_DIR WORK_DIR
# Publishes a fused pose through dds.publish_pose and captures its bytes and those of the rig's
# /tf_static message (CAPTURE_EXE), then decodes
# them with the npm packages pinned in SOURCE_DIR/package-lock.json (installed into WORK_DIR with
# `npm ci` on first use) and compares every value (decode_pose.mjs). Skips (exit 77) with a message
# when node, npm or the packages are not available (offline, no cache).
set -euo pipefail
capture="$1" src="$2" work="$3"

skip() { echo "SKIP: $*" >&2; exit 77; }
command -v node >/dev/null || skip "node is not installed (Debian: nodejs); the independent CDR decoder needs it"

mkdir -p "$work"
cp "$src/package.json" "$src/package-lock.json" "$src/decode_pose.mjs" "$work/"
# Installed once per lock file (node_modules/.rgbdflow-installed is a copy of the lock it came from).
if ! cmp -s "$src/package-lock.json" "$work/node_modules/.rgbdflow-installed" 2>/dev/null; then
  command -v npm >/dev/null || skip "npm is not installed; cannot install @foxglove/rosmsg2-serialization"
  rm -rf "$work/node_modules"
  if ! (cd "$work" && timeout 180 npm ci --no-audit --no-fund --loglevel=error); then
    skip "npm ci could not install @foxglove/rosmsg2-serialization and @foxglove/rosmsg-msgs-common (offline and not in npm's cache?)"
  fi
  cp "$src/package-lock.json" "$work/node_modules/.rgbdflow-installed"
fi

"$capture" "$work/out"
node "$work/decode_pose.mjs" "$work/out/pose.cdr" "$work/out/tf_static.cdr" "$work/out/expected.json"

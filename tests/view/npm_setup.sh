#!/usr/bin/env bash
# CTest fixture of the live-view tests: the npm packages of tests/view/package-lock.json
# (@foxglove/ws-protocol, ws, playwright-core) in node_modules beside it, installed with `npm ci`
# unless that lock is already installed (then it takes well under a second).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")"
if [ -f node_modules/.package-lock.json ] && [ node_modules/.package-lock.json -nt package-lock.json ] &&
  node -e 'require("@foxglove/ws-protocol"); require("ws"); require("playwright-core")' 2>/dev/null; then
  echo "npm packages already installed"
  exit 0
fi
npm ci --no-audit --no-fund --loglevel=error
touch node_modules/.package-lock.json

#!/usr/bin/env bash
# Shared by scripts/demo.sh and scripts/test.sh: install what is missing (Debian 12, as root or
# through sudo), then configure and build rgbdflow in build/ (Release, ccache, 2 jobs by default).
set -euo pipefail

RGBDFLOW_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BUILD_DIR="${RGBDFLOW_BUILD_DIR:-$RGBDFLOW_ROOT/build}"
JOBS="${RGBDFLOW_JOBS:-2}"
# ccache hits across clones in different folders (paths under the repo are hashed relative).
export CCACHE_BASEDIR="${CCACHE_BASEDIR:-$RGBDFLOW_ROOT}"

# Debian packages the build, the tests and the plots need.
PACKAGES=(
  build-essential cmake ninja-build ccache pkg-config
  libeigen3-dev libopencv-dev libtbb-dev nlohmann-json3-dev libvalijson-dev
  libboost-dev libboost-filesystem-dev libcli11-dev libspdlog-dev libfmt-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  libfreenect-dev libfreenect-bin gnuplot-nox
  cyclonedds-dev cyclonedds-tools libceres-dev
  chromium  # the live view's browser test (tests/view), headless
)
# The live view's tests run on Node.js (tests/view, their npm packages from tests/view/package-lock.json):
# Debian's nodejs and npm, unless a node is already on PATH (then that one is used, not replaced).
if ! command -v node >/dev/null 2>&1 || ! command -v npm >/dev/null 2>&1; then
  PACKAGES+=(nodejs npm)
fi

log() { printf '\033[1m[rgbdflow]\033[0m %s\n' "$*" >&2; }

ensure_packages() {
  local missing=()
  for p in "${PACKAGES[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  if [ ${#missing[@]} -eq 0 ]; then
    return 0
  fi
  log "installing ${#missing[@]} missing Debian packages: ${missing[*]}"
  local sudo=()
  if [ "$(id -u)" -ne 0 ]; then
    command -v sudo >/dev/null || { log "not root and no sudo: install these packages first: ${missing[*]}"; exit 1; }
    sudo=(sudo)
  fi
  export DEBIAN_FRONTEND=noninteractive
  "${sudo[@]}" apt-get update -qq
  "${sudo[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
}

build_project() {
  if [ ! -f "$BUILD_DIR/build.ninja" ]; then
    log "configuring in $BUILD_DIR"
    cmake -S "$RGBDFLOW_ROOT" -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=Release "$@"
  fi
  # BUILD_TARGET: one target instead of everything (scripts/demo.sh: rgbdflow_runtime, the CLI and
  # the plugins, without the test suites and benchmarks).
  if [ -n "${BUILD_TARGET:-}" ]; then
    log "building $BUILD_TARGET (${JOBS} jobs)"
    cmake --build "$BUILD_DIR" -j "$JOBS" --target "$BUILD_TARGET"
  else
    log "building (${JOBS} jobs)"
    cmake --build "$BUILD_DIR" -j "$JOBS"
  fi
}

#!/usr/bin/env bash
# Builds (if needed) the GPU tests and benchmark and copies them, with the plugins they load and
# every shared library they need that a bare Ubuntu 24.04 machine with only the CUDA toolkit and
# driver lacks, into bundle/ (git-ignored). libcudart is carried too. Run from anywhere:
#   scripts/gpu-bundle.sh [build-folder]      (default: build-cuda)
# Then on the GPU machine, from the repo root: scripts/gpu-check.sh (bundle/ must travel along:
# it is ignored by git, so name it in the device tool's carry list).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="${1:-$root/build-cuda}"
bundle="$root/bundle"
limit_mb=60

if [[ ! -f "$build/build.ninja" ]]; then
  cmake -S "$root" -B "$build" -G Ninja \
    -DRGBDFLOW_COMPONENTS="core;plugins/capture;plugins/depth;plugins/markers;cuda;tests/cuda;bench/cuda" \
    -DRGBDFLOW_BUILD_BENCHMARKS=ON
fi
jobs="${RGBDFLOW_JOBS:-2}"
ninja -C "$build" -j"$jobs" rgbdflow_cuda_test rgbdflow_cuda_stages_test rgbdflow_bench_cuda \
  rgbdflow-cuda rgbdflow-depth rgbdflow-markers
# The CLI and every plugin, so the GPU machine can run graphs/five_kinect_gpu.json end to end.
if ninja -C "$build" -t targets all 2>/dev/null | grep -q '^rgbdflow:'; then
  ninja -C "$build" -j"$jobs" rgbdflow rgbdflow-simulator rgbdflow-filters rgbdflow-fusion rgbdflow-eval
fi

rm -rf "$bundle"
mkdir -p "$bundle/bin" "$bundle/lib" "$bundle/plugins"
bins=("$build/tests/cuda/rgbdflow_cuda_test" "$build/tests/cuda/rgbdflow_cuda_stages_test"
      "$build/bench/cuda/rgbdflow_bench_cuda")
[[ -x "$build/apps/rgbdflow" ]] && bins+=("$build/apps/rgbdflow")
plugins=()
# (capture.playback and io, which need OpenCV imgcodecs and its many dependencies, stay out.)
for p in cuda depth markers simulator filters fusion eval; do
  [[ -f "$build/plugins/librgbdflow-$p.so" ]] && plugins+=("$build/plugins/librgbdflow-$p.so")
done
cp "${bins[@]}" "$bundle/bin/"
cp "${plugins[@]}" "$bundle/plugins/"

# Libraries the base system provides (glibc, the loader) and the driver's libcuda stay out.
skip='^(linux-vdso|ld-linux|libc\.so|libm\.so|libpthread|libdl\.so|librt\.so|libcuda\.so|libnvidia)'
ldd "${bins[@]}" "${plugins[@]}" 2>/dev/null | awk '/=> \// {print $1, $3}' | sort -u |
  while read -r name path; do
    [[ "$name" =~ $skip ]] && continue
    cp -L "$path" "$bundle/lib/$name"
  done
strip --strip-unneeded "$bundle"/bin/* "$bundle"/plugins/*.so "$bundle"/lib/*.so* 2>/dev/null || true

cat > "$bundle/run.sh" <<'RUN'
#!/usr/bin/env bash
# bundle/run.sh PROGRAM [ARGS...]: runs one of bundle/bin with the bundle's libraries and plugins.
here="$(cd "$(dirname "$0")" && pwd)"
export LD_LIBRARY_PATH="$here/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
export RGBDFLOW_TEST_PLUGIN_DIR="$here/plugins" RGBDFLOW_PLUGIN_PATH="$here/plugins"
prog="$1"; shift
exec "$here/bin/$prog" "$@"
RUN
chmod +x "$bundle/run.sh"

size_mb=$(du -sm "$bundle" | cut -f1)
echo "bundle: $bundle, ${size_mb} MB ($(ls "$bundle/lib" | wc -l) libraries)"
if (( size_mb >= limit_mb )); then
  echo "bundle is ${size_mb} MB, over the ${limit_mb} MB limit" >&2
  exit 1
fi

#!/usr/bin/env bash
# The one place that configures and builds flatmpc, so the main job
# (scripts/run.sh) and the test suite (scripts/test.sh) share one Release
# build in build/: whichever runs second compiles nothing the first built.
# Usage: scripts/build.sh [--sanitize | --tsan] [TARGET ...]
#   (none)      Release build in build/ (everything: the tests, the
#               benchmarks, the binary, the Python module)
#   --sanitize  ASan + UBSan in build-asan/
#   --tsan      ThreadSanitizer in build-tsan/
# TARGETs build only those targets. Prints nothing but CMake's and Ninja's
# own lines; the last line of stdout is the build folder.
set -euo pipefail
cd "$(dirname "$0")/.."

build_dir=build
cmake_args=(-DCMAKE_BUILD_TYPE=Release)
# Sanitizer builds: optimised, with line tables only (-g1: stack traces keep
# file and line, the build takes far less time than with -g).
sanitized=(-DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_FLAGS=-g1 -DFLATMPC_BUILD_BENCHMARKS=OFF)
case "${1:-}" in
  --sanitize) build_dir=build-asan; cmake_args=("${sanitized[@]}" -DFLATMPC_SANITIZE=ON); shift ;;
  --tsan) build_dir=build-tsan; cmake_args=("${sanitized[@]}" -DFLATMPC_TSAN=ON); shift ;;
esac
targets=()
for t in "$@"; do targets+=(--target "$t"); done

# ccache is installed by scripts/setup.sh, so every caller uses it; paths
# relative to the checkout give hits across clones. The launcher is part of
# the cache, so a caller without it would reconfigure and rebuild everything.
if command -v ccache >/dev/null; then
  export CCACHE_BASEDIR="$PWD" CCACHE_NOHASHDIR=1
  cmake_args+=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
else
  cmake_args+=(-UCMAKE_CXX_COMPILER_LAUNCHER)
fi
cmake -S . -B "$build_dir" -G Ninja "${cmake_args[@]}" >/dev/null
cmake --build "$build_dir" --parallel "$(nproc)" "${targets[@]}" >&2
echo "$build_dir"

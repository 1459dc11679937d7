#!/usr/bin/env bash
# Sets up, configures, builds and runs the whole test suite. Exit status is
# ctest's. Usage: scripts/test.sh [--sanitize | --tsan]
#   --sanitize  the whole suite under ASan + UBSan, in build-asan/
#   --tsan      the concurrency tests (server, clients, concurrent readers of
#               one store) under ThreadSanitizer, in build-tsan/
set -euo pipefail
cd "$(dirname "$0")/.."

build_dir=build
cmake_args=(-DCMAKE_BUILD_TYPE=Release)
# Sanitizer builds: optimised, with line tables only (-g1: stack traces keep
# file and line, the build takes far less time than with -g).
sanitized=(-DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_FLAGS=-g1 -DFLATMPC_BUILD_BENCHMARKS=OFF)
if [ "${1:-}" = "--sanitize" ]; then
  build_dir=build-asan
  cmake_args=("${sanitized[@]}" -DFLATMPC_SANITIZE=ON)
fi

targets=()
tests=()
if [ "${1:-}" = "--tsan" ]; then
  build_dir=build-tsan
  cmake_args=("${sanitized[@]}" -DFLATMPC_TSAN=ON)
  targets=(--target server_test client_test locator_test)
  tests=(-R "^(Server\.|Client|Controller\.Concurrent)")
  export TSAN_OPTIONS=${TSAN_OPTIONS:-halt_on_error=1:second_deadlock_stack=1}
fi

bash scripts/setup.sh
if command -v ccache >/dev/null; then  # paths relative to the checkout: hits across clones
  export CCACHE_BASEDIR="$PWD" CCACHE_NOHASHDIR=1
  cmake_args+=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
fi
cmake -S . -B "$build_dir" -G Ninja "${cmake_args[@]}"
cmake --build "$build_dir" --parallel "$(nproc)" "${targets[@]}"
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
ctest --test-dir "$build_dir" --output-on-failure --parallel "$(nproc)" --timeout 600 "${tests[@]}"

#!/usr/bin/env bash
# Sets up, configures, builds and runs the whole test suite. Exit status is
# ctest's. Usage: scripts/test.sh [--sanitize | --tsan]
#   --sanitize  the whole suite under ASan + UBSan, in build-asan/
#   --tsan      the concurrency tests (server, clients, concurrent readers of
#               one store) under ThreadSanitizer, in build-tsan/
set -euo pipefail
cd "$(dirname "$0")/.."

mode=()
targets=()
tests=()
case "${1:-}" in
  --sanitize) mode=(--sanitize) ;;
  --tsan)
    mode=(--tsan)
    targets=(server_test client_test locator_test)
    tests=(-R "^(Server\.|Client|Controller\.Concurrent)")
    export TSAN_OPTIONS=${TSAN_OPTIONS:-halt_on_error=1:second_deadlock_stack=1}
    ;;
  "") ;;
  *) echo "test.sh: unknown argument $1 (use --sanitize or --tsan)" >&2; exit 2 ;;
esac

bash scripts/setup.sh
# The same configuration as the main job's (scripts/build.sh): after
# scripts/run.sh this compiles nothing.
build_dir=$(bash scripts/build.sh "${mode[@]}" "${targets[@]}" | tail -n 1)
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
ctest --test-dir "$build_dir" --output-on-failure --parallel "$(nproc)" --timeout 600 "${tests[@]}"

#!/usr/bin/env bash
# Builds the libFuzzer targets with clang (ASan + UBSan) in build-fuzz/ and
# fuzzes each for SECONDS (default 600), starting from the checked-in seed
# corpus (fuzz/corpus/<target>, copied: new inputs stay in build-fuzz/).
# A crash is written to build-fuzz/artifacts/<target>/; copy it into
# fuzz/regressions/<target>/ once fixed, so ctest replays it for ever.
#   scripts/fuzz.sh [SECONDS] [TARGET...]     (targets: store_loader tcp_frame http_body http_answer config)
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-600}
shift || true
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(store_loader tcp_frame http_body http_answer config)

bash scripts/setup.sh
cmake -S . -B build-fuzz -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER=clang++ \
  -DFLATMPC_FUZZ=ON -DFLATMPC_BUILD_TESTS=OFF -DFLATMPC_BUILD_BENCHMARKS=OFF >/dev/null
cmake --build build-fuzz --parallel "$(nproc)" --target "${targets[@]/#/fuzz_}"

status=0
for t in "${targets[@]}"; do
  work=build-fuzz/corpus/$t artifacts=build-fuzz/artifacts/$t/
  mkdir -p "$work" "$artifacts"
  cp -n fuzz/corpus/"$t"/* "$work"/ 2>/dev/null || true
  echo "== fuzz_$t for ${seconds} s"
  if build-fuzz/fuzz/fuzz_"$t" -max_total_time="$seconds" -rss_limit_mb=4096 -max_len=65536 \
      -artifact_prefix="$artifacts" -print_final_stats=1 "$work" 2>build-fuzz/fuzz_"$t".log; then
    grep -E "^Done|stat::number_of_executed_units|stat::peak_rss_mb" build-fuzz/fuzz_"$t".log
  else
    status=1
    tail -40 build-fuzz/fuzz_"$t".log
    echo "fuzz_$t: FINDING, see $artifacts"
  fi
done
exit $status

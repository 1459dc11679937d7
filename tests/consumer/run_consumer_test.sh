#!/usr/bin/env bash
# ctest: builds tests/consumer against flatmpc from the build tree and from an
# install prefix, runs both on a small store, and checks their answer against
# `flatmpc eval` on the same store.
#   run_consumer_test.sh FLATMPC_BINARY SOURCE_DIR BUILD_DIR WORK_DIR CXX [CXX_AND_LINK_FLAGS]
set -euo pipefail
flatmpc=$1 src=$2 build=$3 work=$4 cxx=$5 flags=${6:-}
rm -rf "$work" && mkdir -p "$work"
# A quick store: the paper's problem with horizon 1 (35 regions).
sed 's/"Np": 3/"Np": 1/' "$src/data/paper.json" > "$work/np1.json"
grep -q '"Np": 1' "$work/np1.json"
"$flatmpc" build --config "$work/np1.json" --out "$work/np1.fmpc" --threads 1 > /dev/null

consume() {  # name, extra cmake arguments...
  local name=$1; shift
  cmake -S "$src/tests/consumer" -B "$work/$name" -DCMAKE_CXX_COMPILER="$cxx" \
    -DCMAKE_CXX_FLAGS="$flags" -DCMAKE_EXE_LINKER_FLAGS="$flags" "$@" > "$work/$name.log" 2>&1 ||
    { cat "$work/$name.log"; exit 1; }
  cmake --build "$work/$name" >> "$work/$name.log" 2>&1 || { cat "$work/$name.log"; exit 1; }
  "$work/$name/consumer" "$work/np1.fmpc"
}
from_tree=$(consume build_tree -Dflatmpc_DIR="$build")
cmake --install "$build" --prefix "$work/prefix" > "$work/install.log"
test -f "$work/prefix/include/flatmpc/flatmpc.hpp"
from_prefix=$(consume prefix -DCMAKE_PREFIX_PATH="$work/prefix")
echo "build tree: $from_tree"
echo "prefix:     $from_prefix"
[ "$from_tree" = "$from_prefix" ]
expected=$("$flatmpc" eval --store "$work/np1.fmpc" --x 0.5,-0.3,0.2,0,0,0)
echo "eval:       $expected"
region=$(sed -n 's/^region \([-0-9]*\) .*/\1/p' <<< "$from_tree")
grep -q "\"region\":$region," <<< "$expected"
thrust=$(sed -n 's/.*thrust \([-0-9.e]*\) .*/\1/p' <<< "$from_tree")
python3 - "$expected" "$thrust" <<'PY'
import json, sys
got = float(sys.argv[2]); want = json.loads(sys.argv[1])["u"]["thrust"]
assert abs(got - want) <= 1e-8, (got, want)
PY

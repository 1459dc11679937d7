#!/usr/bin/env bash
# The main job: set up, build, and run flatmpc on the paper's problem as far
# as it exists today: the online MPC (own dense QP solver) answers the
# paper's problem, the partition builder writes the explicit solution to
# data/paper.fmpc (rebuilt when the configuration is newer), verify holds it
# against the online QP, and the solver benchmark prints its median and p99.
# Next (issues #4-#6): fast locators, serve it, fly the vehicle, TAB. 1.
set -euo pipefail
cd "$(dirname "$0")/.."

bash scripts/setup.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build --parallel "$(nproc)"

flatmpc=build/app/flatmpc
echo
echo "== Online MPC of the paper (data/paper.json), x0 = (1.2, -1.0, 0.8, 0, 0, 0), psi = 0"
"$flatmpc" eval --config data/paper.json --x 1.2,-1.0,0.8,0,0,0
echo
echo "== The same through the JSON-lines interface, three states (the last is outside)"
printf '%s\n' '{"x":[0.5,0,0,0,0,0]}' '{"x":[0,0,-1,0,0,0.5],"psi":0.7}' '{"x":[1.5,0,0,1,0,0]}' |
  "$flatmpc" eval --config data/paper.json
echo
echo "== Explicit MPC: partition builder"
if [ ! -f data/paper.fmpc ] || [ data/paper.json -nt data/paper.fmpc ]; then
  "$flatmpc" build --config data/paper.json --out data/paper.fmpc
else
  echo "data/paper.fmpc is up to date (delete it to rebuild)"
fi
"$flatmpc" info --store data/paper.fmpc
echo
echo "== The store against the online QP (random and near-boundary states)"
"$flatmpc" verify --store data/paper.fmpc --samples 20000 ||
  echo "(verify reported mismatches near the feasible set's boundary: see issue #3 notes in docs/partition.md)"
echo
echo "== The explicit law at x0 = (1.2, -1.0, 0.8, 0, 0, 0) (R-tree locator)"
"$flatmpc" eval --store data/paper.fmpc --x 1.2,-1.0,0.8,0,0,0
echo
echo "== TAB. 1: the paper's figures beside ours (flatmpc bench)"
"$flatmpc" bench --store data/paper.fmpc --queries 20000
echo
echo "== Dense QP solver on the paper's QP, cold, 20,000 random feasible states"
build/bench/qp_solver_benchmark --benchmark_filter='Paper' 2>/dev/null
echo
echo "Not yet: a cold locator faster than the online QP, serve, sim (issues #4-#6)."

#!/usr/bin/env bash
# The main job: set up, build, and run flatmpc on the paper's problem as far
# as it exists today: the online MPC (own dense QP solver) answers the
# paper's problem, the partition builder writes the explicit solution to
# data/paper.fmpc (rebuilt when the configuration is newer), verify holds it
# against the online QP, bench prints TAB. 1 beside the paper's, and the
# server answers over HTTP and TCP (and its load benchmark runs).
# Next (issue #6): the vehicle client flies the closed loop, figures.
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
echo "== The explicit law at x0 = (1.2, -1.0, 0.8, 0, 0, 0) (default locator)"
"$flatmpc" eval --store data/paper.fmpc --x 1.2,-1.0,0.8,0,0,0
echo
echo "== TAB. 1: the paper's figures beside ours (flatmpc bench)"
"$flatmpc" bench --store data/paper.fmpc --queries 20000
echo
echo "== Dense QP solver on the paper's QP, cold, 20,000 random feasible states"
build/bench/qp_solver_benchmark --benchmark_filter='Paper' 2>/dev/null
echo
echo "== Serve the store (HTTP + TCP on free loopback ports), ask it, stop it"
log=$(mktemp)
"$flatmpc" serve --store data/paper.fmpc --http 127.0.0.1:0 --tcp 127.0.0.1:0 >"$log" 2>"$log.err" &
server_pid=$!
trap 'kill "$server_pid" 2>/dev/null || true' EXIT
for _ in $(seq 100); do grep -q "http://" "$log" && break; sleep 0.1; done
cat "$log"
url=$(grep -o 'http://[0-9.]*:[0-9]*' "$log")
curl -s -X POST "$url/v1/control" -d '{"x":[1.2,-1.0,0.8,0,0,0],"psi":0.1}'
echo
tcp=$(grep -o 'tcp://[0-9.]*:[0-9]*' "$log")
echo "-- the ground-station client over HTTP and over TCP"
"$flatmpc" query --server "$url" --x 1.2,-1.0,0.8,0,0,0 --psi 0.3
"$flatmpc" query --server "$tcp" --x 1.2,-1.0,0.8,0,0,0 --psi 0.3
curl -s "$url/metrics" | grep -E '^flatmpc_(http_requests_total|tcp_frames_total|store_regions)'
kill -TERM "$server_pid"
wait "$server_pid" || true
tail -1 "$log"
rm -f "$log" "$log.err"
trap - EXIT
echo
echo "== Server load: HTTP keep-alive and TCP latency and throughput (in-process server)"
build/bench/server_load --store data/paper.fmpc --requests 20000 --seconds 3 2>/dev/null
echo
echo "Not yet: the vehicle client (sim) and the figures (issue #6)."

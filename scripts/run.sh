#!/usr/bin/env bash
# The main job on a fresh Debian 12 machine: set up, build, build the paper's
# store (reused while data/paper.json and the binary are older), check it against the online
# QP and certify its coverage (either failing stops the job), run its C export on the
# STM32F405 under QEMU (out/embedded.json; a missed target stops the job), serve it, fly the
# vehicle client over TCP, ask the ground-station client
# over HTTP, stop the server, and write FIG. 1, FIG. 2 and TAB. 1 (with our
# figures beside the paper's) and a waypoint mission (out/mission.png; a
# waypoint not reached stops the job) into out/ (or $FLATMPC_OUT).
set -euo pipefail
cd "$(dirname "$0")/.."

bash scripts/setup.sh
bash scripts/build.sh >/dev/null  # the test suite's build too (scripts/test.sh)

flatmpc=build/app/flatmpc
out=${FLATMPC_OUT:-out}
mkdir -p "$out"
echo
echo "== Online MPC of the paper (data/paper.json), x0 = (1.2, -1.0, 0.8, 0, 0, 0), psi = 0"
"$flatmpc" eval --config data/paper.json --x 1.2,-1.0,0.8,0,0,0
echo
echo "== The same through the JSON-lines interface, three states (the last is outside)"
printf '%s\n' '{"x":[0.5,0,0,0,0,0]}' '{"x":[0,0,-1,0,0,0.5],"psi":0.7}' '{"x":[1.5,0,0,1,0,0]}' |
  "$flatmpc" eval --config data/paper.json
echo
echo "== Explicit MPC: partition builder"
# Rebuilt when the configuration or the builder is newer than the store.
if [ ! -f data/paper.fmpc ] || [ data/paper.json -nt data/paper.fmpc ] ||
  [ "$flatmpc" -nt data/paper.fmpc ]; then
  "$flatmpc" build --config data/paper.json --out data/paper.fmpc
else
  echo "data/paper.fmpc is newer than data/paper.json and the binary (delete it to rebuild)"
fi
"$flatmpc" info --store data/paper.fmpc
echo
echo "== The store against the online QP (random and near-boundary states)"
"$flatmpc" verify --store data/paper.fmpc --samples 20000
echo
echo "== Coverage certificate: beyond every facet of every region lies a region or the end of the feasible set"
"$flatmpc" verify --store data/paper.fmpc --coverage
echo
echo "== The law on the vehicle's microcontroller: the float C export on the STM32F405 (QEMU),"
echo "   answers compared with the library's, footprint and instruction targets checked"
scripts/embedded.sh --store data/paper.fmpc --out "$out/embedded.json" --check-targets
echo
echo "== The explicit law at x0 = (1.2, -1.0, 0.8, 0, 0, 0) (default locator)"
"$flatmpc" eval --store data/paper.fmpc --x 1.2,-1.0,0.8,0,0,0
echo
echo "== Benchmark: every locator and the online QP on the same 20,000 states (TAB. 1 below)"
"$flatmpc" bench --store data/paper.fmpc --queries 20000 --interleave 100 --json >"$out/bench.json"
echo "wrote $out/bench.json"
echo
echo "== Dense QP solver on the paper's QP, cold, 20,000 random feasible states"
build/bench/qp_solver_benchmark --benchmark_filter='Paper' 2>/dev/null
echo
echo "== Serve the store (HTTP + TCP on free loopback ports), fly the vehicle, ask it, stop it"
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
echo "-- the vehicle over TCP: 400 steps from x0 = (1.2, -1.0, 0.8, 0, 0, 0), yaw turning at 0.2 rad/s"
"$flatmpc" sim --server "$tcp" --store data/paper.fmpc --fallback embedded \
  --x0 1.2,-1.0,0.8,0,0,0 --steps 400 --yaw-rate 0.2 --out "$out/flight_tcp.csv"
echo "-- the ground station over HTTP, at the vehicle's last state"
last=$(tail -1 "$out/flight_tcp.csv" | cut -d, -f3-8)
"$flatmpc" query --server "$url" --x "$last"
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
echo "== FIG. 1, FIG. 2 and TAB. 1 from our own runs"
/usr/bin/python3 scripts/figures.py --flatmpc "$flatmpc" --store data/paper.fmpc --out "$out" \
  --bench "$out/bench.json"
echo
echo "== The ground-station page (GET /) in headless Chromium while the vehicle flies over TCP"
bash tests/ground_station_test.sh "$flatmpc" data/paper.fmpc data/paper.json "$out/ground_station.png"
echo
echo "== Python: import flatmpc (build/python), 200,000 states through evaluate_batch"
PYTHONPATH=build/python /usr/bin/python3 bench/python_batch.py --store data/paper.fmpc --repeats 3
echo
echo "Outputs in $out/: fig1_sets.png, fig2_time_and_regions.png, tab1.md, tab1.png,"
echo "ground_station.png (the page at GET /), mission.png and mission.csv (a 1 m square of"
echo "waypoints), embedded.json (the C export on"
echo "the STM32F405), bench.json, flight_tcp.csv (the vehicle over TCP) and sim_*.csv (the"
echo "flights of FIG. 2)."

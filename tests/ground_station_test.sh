#!/usr/bin/env bash
# ctest and the main job: the ground-station page in a real browser. Serves
# a store, flies the vehicle client against it over TCP (paced at 10 steps
# a second, real time for Ts = 0.1 s), loads GET / in headless Chromium, reads the DOM after a
# virtual-time budget and checks the store's region count and a vehicle
# row, and that vehicle names built to break out of markup (issue 29: a
# stored XSS once set the page's title) are shown as text, run nothing, and
# that the page and its script come with a Content-Security-Policy; with a
# fourth argument, also saves a screenshot there.
#   ground_station_test.sh FLATMPC_BINARY STORE CONFIG [SCREENSHOT.png]
# Exit 0 when the checks pass; 77 (ctest: skipped) without Chromium.
set -euo pipefail
flatmpc=$1 store=$2 config=$3 shot=${4:-}
browser=$(command -v chromium || command -v chromium-browser || true)
if [ -z "$browser" ]; then
  echo "ground_station_test: SKIPPED: no chromium (scripts/setup.sh installs it)"
  exit 77
fi
work=$(mktemp -d)
server_pid="" sim_pid=""
cleanup() {
  [ -n "$sim_pid" ] && kill "$sim_pid" 2>/dev/null || true
  [ -n "$server_pid" ] && kill "$server_pid" 2>/dev/null || true
  wait 2>/dev/null || true
  rm -rf "$work"
}
trap cleanup EXIT

"$flatmpc" serve --store "$store" --http 127.0.0.1:0 --tcp 127.0.0.1:0 >"$work/serve.out" 2>&1 &
server_pid=$!
for _ in $(seq 1 300); do
  grep -q "tcp://" "$work/serve.out" 2>/dev/null && break
  sleep 0.1
done
line=$(grep -m1 "tcp://" "$work/serve.out") || { cat "$work/serve.out"; exit 1; }
http=$(echo "$line" | grep -o 'http://[0-9.]*:[0-9]*')
tcp=$(echo "$line" | grep -o 'tcp://[0-9.]*:[0-9]*')
regions=$("$flatmpc" info --store "$store" --json | grep -o '"regions":[0-9]*' | head -1 | cut -d: -f2)

"$flatmpc" sim --server "$tcp" --config "$config" --x0 1.2,-1.0,0.8,0,0,0 --steps 600 --rate 10 \
  >"$work/sim.out" 2>&1 &
sim_pid=$!
# Wait until the server lists the vehicle (it is flying), at most 30 s.
for _ in $(seq 1 300); do
  curl -s "$http/v1/vehicles" | grep -q '"tcp 127.0.0.1:' && break
  sleep 0.1
done
curl -s "$http/v1/vehicles" | grep -q '"tcp 127.0.0.1:' || {
  echo "ground_station_test: the vehicle never appeared in /v1/vehicles"; exit 1; }

# Hostile names, as any client of the API could send them.
hostile=("<img src=x onerror=document.title='pwned'>" '"><svg onload=document.title=1>'
         "a'b\"c<d>&e")
for name in "${hostile[@]}"; do
  body=$(python3 -c 'import json,sys; print(json.dumps({"x":[0.1,0,0,0,0,0],"vehicle":sys.argv[1]}))' "$name")
  curl -s -o /dev/null -w '%{http_code}\n' -X POST "$http/v1/control" -d "$body" | grep -q 200 || {
    echo "ground_station_test: the server refused a query named $name"; exit 1; }
done
for path in / /ui.js; do
  curl -s -D - -o /dev/null "$http$path" | grep -qi "^content-security-policy: .*script-src 'self'" || {
    echo "ground_station_test: $path has no Content-Security-Policy forbidding inline script"; exit 1; }
done

flags=(--headless --no-sandbox --disable-gpu --disable-dev-shm-usage --no-first-run
       --user-data-dir="$work/profile" --virtual-time-budget=4000 --window-size=1280,1500)
timeout 120 "$browser" "${flags[@]}" --dump-dom "$http/" >"$work/dom.html" 2>"$work/chromium.err" || {
  echo "ground_station_test: chromium failed"; tail -5 "$work/chromium.err"; exit 1; }
grep -q "<b id=\"regions\">$regions</b>" "$work/dom.html" || {
  echo "ground_station_test: the page does not show $regions regions"; grep -o 'store-line.\{0,300\}' "$work/dom.html"; exit 1; }
grep -q 'class="vehicle[^"]*" data-id="tcp 127.0.0.1:' "$work/dom.html" || {
  echo "ground_station_test: no vehicle row"; grep -o '<tbody>.\{0,300\}' "$work/dom.html"; exit 1; }
grep -q '<title>flatmpc ground station</title>' "$work/dom.html" || {
  echo "ground_station_test: a vehicle's name ran as script (title: $(grep -o '<title>[^<]*' "$work/dom.html"))"
  exit 1; }
if grep -q '<img src="x"\|<svg' "$work/dom.html"; then
  echo "ground_station_test: a vehicle's name became markup"; exit 1
fi
grep -q '&lt;img src=x onerror=document.title=.pwned.&gt;' "$work/dom.html" || {
  echo "ground_station_test: the hostile name is not shown as text"; grep -o '<tbody>.\{0,600\}' "$work/dom.html"; exit 1; }
if [ -n "$shot" ]; then
  mkdir -p "$(dirname "$shot")"
  timeout 120 "$browser" "${flags[@]}" --screenshot="$shot" "$http/" >/dev/null 2>&1 || {
    echo "ground_station_test: the screenshot failed"; exit 1; }
  [ -s "$shot" ] || { echo "ground_station_test: empty screenshot"; exit 1; }
  echo "ground_station_test: screenshot $shot"
fi
echo "ground_station_test: the page shows $regions regions, the vehicle flying over TCP, and hostile names as text"

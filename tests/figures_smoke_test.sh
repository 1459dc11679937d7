#!/usr/bin/env bash
# ctest: scripts/figures.py end to end on a small store (the paper's problem
# with horizon 2: with 1 the law ignores the position, so no mission ends):
# it flies every method and the square mission, benchmarks, and writes
# FIG. 1, FIG. 2, TAB. 1 and the mission; each output must exist and the PNGs
# must be images.
#   figures_smoke_test.sh FLATMPC_BINARY SOURCE_DIR WORK_DIR
set -euo pipefail
flatmpc=$1 src=$2 work=$3
rm -rf "$work" && mkdir -p "$work"
sed 's/"Np": 3/"Np": 2/' "$src/data/paper.json" > "$work/np2.json"
"$flatmpc" build --config "$work/np2.json" --out "$work/np2.fmpc" --threads 1 > /dev/null
/usr/bin/python3 "$src/scripts/figures.py" --flatmpc "$flatmpc" --store "$work/np2.fmpc" \
  --out "$work/out" --queries 200 --steps 60 --mission-steps 1600 > "$work/figures.log"
for f in fig1_sets.png fig2_time_and_regions.png tab1.png mission.png; do
  head -c 8 "$work/out/$f" | od -An -tx1 | grep -q "89 50 4e 47" || { echo "$f is not a PNG"; exit 1; }
done
grep -q "| Number of regions (M) | 19612 |" "$work/out/tab1.md" || { cat "$work/out/tab1.md"; exit 1; }
[ "$(wc -l < "$work/out/sim_walk.csv")" -eq 61 ] || { echo "sim_walk.csv: not 60 steps"; exit 1; }
grep -q "wrote .*tab1.png" "$work/figures.log"
grep -q "mission: waypoints reached at steps \[[0-9]" "$work/figures.log" || { cat "$work/figures.log"; exit 1; }
rm -rf "$work"
echo "figures.py: all outputs written"

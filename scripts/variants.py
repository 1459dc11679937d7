#!/usr/bin/env python3
"""Builds the explicit MPC for variants of the paper's setup and prints a
Markdown table (regions, build seconds, store bytes) for docs/partition.md.

Usage: scripts/variants.py [--flatmpc build/app/flatmpc] [--threads 2] [--timeout 600] [NAME ...]
Each variant is data/paper.json with a few fields changed; configurations and
stores go to a temporary folder. A build that exceeds the timeout is reported
as such.
"""
import argparse
import copy
import json
import os
import re
import subprocess
import sys
import tempfile
import time

VARIANTS = {
    "Np1": {"mpc.Np": 1},
    "Np2": {"mpc.Np": 2},
    "paper": {},
    "Np4": {"mpc.Np": 4},
    "Np5": {"mpc.Np": 5},
    "sv_5_3": {"flat_input_set.s1": 5, "flat_input_set.s2": 3},
    "sv_9_2": {"flat_input_set.s1": 9, "flat_input_set.s2": 2},
    "sv_9_3": {"flat_input_set.s1": 9, "flat_input_set.s2": 3},
    "riccati": {"mpc.terminal_cost": "riccati"},
    "terminal_box": {"mpc.terminal_set": {"lower": [-0.5] * 3 + [-0.5] * 3, "upper": [0.5] * 3 + [0.5] * 3}},
}


def apply(config, changes):
    out = copy.deepcopy(config)
    for path, value in changes.items():
        node = out
        keys = path.split(".")
        for k in keys[:-1]:
            node = node[k]
        node[keys[-1]] = value
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--flatmpc", default="build/app/flatmpc")
    ap.add_argument("--config", default="data/paper.json")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--timeout", type=float, default=600)
    ap.add_argument("names", nargs="*", help="variants to run (default: all)")
    args = ap.parse_args()
    base = json.load(open(args.config))
    names = args.names or list(VARIANTS)
    print("| variant | change | regions | build s (%d threads) | store bytes | coverage |" % args.threads)
    print("|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            changes = VARIANTS[name]
            cfg = os.path.join(tmp, name + ".json")
            store = os.path.join(tmp, name + ".fmpc")
            json.dump(apply(base, changes), open(cfg, "w"))
            change = ", ".join("%s=%s" % (k, json.dumps(v)) for k, v in changes.items()) or "(paper)"
            t0 = time.time()
            try:
                r = subprocess.run([args.flatmpc, "build", "--config", cfg, "--out", store,
                                    "--threads", str(args.threads), "--allow-holes"],
                                   capture_output=True, text=True, timeout=args.timeout)
            except subprocess.TimeoutExpired:
                print("| %s | %s | not finished | > %.0f | | |" % (name, change, args.timeout), flush=True)
                continue
            m = re.search(r": (\d+) critical regions in ([\d.]+) s .* store (\d+) bytes", r.stdout)
            if r.returncode != 0 or not m:
                print("| %s | %s | failed: %s | | | |" % (name, change, (r.stderr or r.stdout).strip()[:80]), flush=True)
                continue
            c = re.search(r"coverage (certified|NOT certified): (\d+) facet points", r.stdout)
            u = re.search(r"passes: (\d+) feasible states", r.stdout)
            cov = "?" if not c else ("certified, %s points" % c.group(2) if c.group(1) == "certified"
                                     else "%s uncovered of %s points" % (u.group(1) if u else "?", c.group(2)))
            print("| %s | %s | %s | %s | %s | %s |" % (name, change, m.group(1), m.group(2), m.group(3), cov),
                  flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

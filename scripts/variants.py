#!/usr/bin/env python3
"""Builds the explicit MPC for variants of the paper's setup and prints a
Markdown table (regions, build seconds, store bytes) for docs/partition.md.

Usage: scripts/variants.py [--flatmpc build/app/flatmpc] [--threads 2] [--timeout 1800]
                           [--verify] [NAME ...]
Each variant is data/paper.json with a few fields changed; configurations and
stores go to a temporary folder. Every store must be certified: a build that
the certificate refuses, fails or exceeds the timeout is reported as such, and
the script exits 1. With --verify, `flatmpc verify --coverage` checks each
store again (from the store's rounded boxes, not the builder's) and must
agree: 0 uncovered, 0 unknown.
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
    ap.add_argument("--timeout", type=float, default=1800, help="seconds per variant (Np5: 30 min)")
    ap.add_argument("--verify", action="store_true",
                    help="also run verify --coverage on each store (a column more)")
    ap.add_argument("names", nargs="*", help="variants to run (default: all)")
    args = ap.parse_args()
    base = json.load(open(args.config))
    names = args.names or list(VARIANTS)
    print("| variant | change | regions | distinct plans | distinct first moves | build s (%d threads) "
          "| store bytes | coverage |%s" % (args.threads, " verify --coverage |" if args.verify else ""))
    print("|---|---|---|---|---|---|---|---|%s" % ("---|" if args.verify else ""))
    failed = 0
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            ok = build_one(args, base, name, tmp)
            failed += not ok
    return 1 if failed else 0


def build_one(args, base, name, tmp):
    """Builds one variant (no --allow-holes: a store with holes is refused,
    and so is this variant) and prints its row; False when it failed."""
    changes = VARIANTS[name]
    cfg = os.path.join(tmp, name + ".json")
    store = os.path.join(tmp, name + ".fmpc")
    json.dump(apply(base, changes), open(cfg, "w"))
    change = ", ".join("%s=%s" % (k, json.dumps(v)) for k, v in changes.items()) or "(paper)"
    row = lambda *cells: print("| %s | %s | " % (name, change) + " | ".join(cells) + " |", flush=True)
    try:
        r = subprocess.run([args.flatmpc, "build", "--config", cfg, "--out", store,
                            "--threads", str(args.threads)],
                           capture_output=True, text=True, timeout=args.timeout)
    except subprocess.TimeoutExpired:
        row("not finished", "", "", "> %.0f" % args.timeout, "", "")
        return False
    m = re.search(r": (\d+) critical regions in ([\d.]+) s .* store (\d+) bytes", r.stdout)
    c = re.search(r"coverage certified: (\d+) facet points", r.stdout)
    if r.returncode != 0 or not m or not c:
        last = ((r.stderr or r.stdout).strip().splitlines() or ["exit %d" % r.returncode])[-1]
        row("failed: %s" % last[:120], "", "", "", "", "")
        return False
    info = subprocess.run([args.flatmpc, "info", "--store", store, "--json"],
                          capture_output=True, text=True, timeout=args.timeout)
    laws = json.loads(info.stdout)["distinct_laws"] if info.returncode == 0 else {}
    cells = [m.group(1), str(laws.get("plans", "?")), str(laws.get("first_moves", "?")),
             m.group(2), m.group(3), "certified, %s points" % c.group(1)]
    agrees = True
    if args.verify:
        v = subprocess.run([args.flatmpc, "verify", "--store", store, "--coverage", "--json",
                            "--threads", str(args.threads)],
                           capture_output=True, text=True, timeout=args.timeout)
        try:
            cov = json.loads(v.stdout)["coverage"]
            agrees = v.returncode == 0 and cov["uncovered"] == 0 and cov["unknown"] == 0
            cells.append("%s: %d points, %d uncovered, %d unknown" % (
                "agrees" if agrees else "DISAGREES", cov["facet_points"], cov["uncovered"],
                cov["unknown"]))
        except (ValueError, KeyError):
            agrees = False
            cells.append("failed: exit %d" % v.returncode)
    row(*cells)
    return agrees


if __name__ == "__main__":
    sys.exit(main())

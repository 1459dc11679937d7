#!/usr/bin/python3
"""flatmpc.Controller.evaluate_batch against one evaluate() call per state,
from Python (issue 16's target: <= 1 us a state for 200,000 states,
including the Python call).

    PYTHONPATH=build/python bench/python_batch.py --store data/paper.fmpc [--states 200000]

States are uniform in the paper's X (about 5 % outside the feasible
set) and seeded; the median of --repeats runs is printed, with the load
average beside it."""
import argparse
import os
import statistics
import time

import numpy as np

import flatmpc


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--store", default="data/paper.fmpc")
    ap.add_argument("--states", type=int, default=200000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--locator", default="grid")
    a = ap.parse_args()
    ctl = flatmpc.Controller(a.store, locator=a.locator)
    lo = np.array([-1.5, -1.5, -1.5, -1.0, -1.0, -1.0])
    X = np.random.default_rng(1).uniform(lo, -lo, size=(a.states, 6))
    psi = np.random.default_rng(2).uniform(-np.pi, np.pi, size=a.states)
    batch = []
    for _ in range(a.repeats):
        t = time.perf_counter()
        out = ctl.evaluate_batch(X, psi=psi, mode="strict")
        batch.append((time.perf_counter() - t) / a.states)
    single = []
    n = min(a.states, 20000)
    for _ in range(a.repeats):
        t = time.perf_counter()
        for i in range(n):
            try:
                ctl.evaluate(X[i], psi=float(psi[i]))
            except flatmpc.OutsideFeasibleSet:
                pass
        single.append((time.perf_counter() - t) / n)
    inside = int((out["status"] == 0).sum())
    b, s = statistics.median(batch), statistics.median(single)
    print("evaluate_batch: %d states (%d inside the feasible set), locator %s: median %.3f us a "
          "state over %d runs; evaluate() one call a state: %.3f us (%.1fx); load average %.2f"
          % (a.states, inside, a.locator, b * 1e6, a.repeats, s * 1e6, s / b, os.getloadavg()[0]))
    print("target <= 1 us a state: %s" % ("met" if b <= 1e-6 else "NOT met"))


if __name__ == "__main__":
    main()

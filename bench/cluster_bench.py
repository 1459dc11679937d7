#!/usr/bin/env python3
"""Throughput and latency through nginx for 1, 2 and 3 replicas against one direct
`flatmpc serve` (issue 18, docs/scaling.md). A benchmark, not a test.

Each configuration is started, loaded with bench/server_load --target-http/--target-tcp
(the same requests, connections and seconds for all), and stopped before the next.
Prints a Markdown table and writes the figures as JSON (--out).

  bench/cluster_bench.py [--build build] [--store data/paper.fmpc] [--replicas 1,2,3]
                         [--requests 20000] [--seconds 3] [--connections 4] [--out out/scaling.json]
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "scripts"))
from cluster import parse_listen_line  # noqa: E402  (serve's banner, parsed in one place)


def load(build, store, http, tcp, a):
    cmd = [os.path.join(build, "bench", "server_load"), "--store", store, "--target-http", http,
           "--target-tcp", tcp, "--requests", str(a.requests), "--seconds", str(a.seconds),
           "--connections", str(a.connections)]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    if r.returncode != 0:
        sys.exit(f"cluster_bench: server_load against {http} failed ({r.returncode}): "
                 f"{r.stdout}{r.stderr}")
    return json.loads(r.stdout)


def direct(build, store, a):
    """One flatmpc serve on free loopback ports, loaded directly."""
    proc = subprocess.Popen([os.path.join(build, "app", "flatmpc"), "serve", "--store", store,
                             "--http", "127.0.0.1:0", "--tcp", "127.0.0.1:0"],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        line = proc.stdout.readline()
        endpoints = parse_listen_line(line)
        if not endpoints:
            sys.exit(f"cluster_bench: flatmpc serve did not start: {line}")
        return load(build, store, *endpoints, a)
    finally:
        proc.terminate()
        proc.wait(30)


def clustered(build, store, replicas, a):
    cluster = os.path.join(ROOT, "scripts", "cluster.sh")
    with tempfile.TemporaryDirectory(prefix="flatmpc-cluster-bench-") as d:
        subprocess.run([cluster, "start", "--replicas", str(replicas), "--store", store, "--http",
                        "127.0.0.1:0", "--tcp", "127.0.0.1:0", "--dir", d, "--flatmpc",
                        os.path.join(build, "app", "flatmpc")], check=True,
                       stdout=subprocess.DEVNULL, timeout=300)
        try:
            with open(os.path.join(d, "cluster.json")) as f:
                c = json.load(f)
            return load(build, store, c["http"], c["tcp"], a)
        finally:
            subprocess.run([cluster, "stop", "--dir", d], check=True, stdout=subprocess.DEVNULL,
                           timeout=120)


def row(name, r):
    h, t = r["http"], r["tcp"]
    return (f"| {name} | {h['throughput_rps']:,.0f} | {h['p50_us']:.0f} | {h['p99_us']:.0f} | "
            f"{t['throughput_fps']:,.0f} | {t['p50_us']:.0f} | {t['p99_us']:.0f} |")


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--build", default=os.path.join(ROOT, "build"))
    p.add_argument("--store", default=os.path.join(ROOT, "data", "paper.fmpc"))
    p.add_argument("--replicas", default="1,2,3")
    p.add_argument("--requests", type=int, default=20000)
    p.add_argument("--seconds", type=float, default=3.0)
    p.add_argument("--connections", type=int, default=4)
    p.add_argument("--out", default=os.path.join(ROOT, "out", "scaling.json"))
    a = p.parse_args()
    store = os.path.abspath(a.store)
    results = {"direct": direct(a.build, store, a)}
    for n in [int(x) for x in a.replicas.split(",")]:
        results[f"nginx_{n}"] = clustered(a.build, store, n, a)
    doc = {"store": store, "cores": os.cpu_count(), "load_average": os.getloadavg(),
           "requests": a.requests, "seconds": a.seconds, "connections": a.connections,
           "when": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "results": results}
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    with open(a.out, "w") as f:
        json.dump(doc, f, indent=2)
    print(f"{os.cpu_count()} cores, load average {doc['load_average'][0]:.2f} at the end; "
          f"HTTP: {a.connections} keep-alive connections; TCP: {a.connections} connections x "
          "32 frames in flight; latency: one connection, one request in flight")
    print("| server | HTTP req/s | HTTP p50 us | HTTP p99 us | TCP frames/s | TCP p50 us | "
          "TCP p99 us |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    print(row("flatmpc serve, direct", results["direct"]))
    for k, r in results.items():
        if k != "direct":
            print(row(f"nginx + {k.split('_')[1]} replica(s)", r))
    errors = sum(r["errors"] for r in results.values())
    if errors:
        sys.exit(f"cluster_bench: {errors} failed requests")
    return 0


if __name__ == "__main__":
    sys.exit(main())

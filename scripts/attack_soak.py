#!/usr/bin/python3
"""Every attack of issue 17 at once against one `flatmpc serve`, with the
service measured from outside meanwhile (docs/hardening.md, "Attack soak").

    scripts/attack_soak.py [--flatmpc build/app/flatmpc] [--store data/paper.fmpc]
                           [--seconds 30] [--json out/attack_soak.json]

The server runs under a 1024-descriptor limit. For --seconds, at once:
300 idle HTTP connections; 80 slowloris connections (a header byte a
second, reopened when cut); a flood of 1,100 more HTTP connections (beyond
the descriptor limit); chunked, gzip, length-less, 100 MB Content-Length and
header-flood requests in turn; a 10,000-query nearest-mode batch far outside
X every 2 s; 24 slices of 300 x 300 states at once, again and again; a TCP peer
dribbling a byte every 2 s; a query named with markup every 0.5 s. Measured: a fresh HTTP client every 200 ms
(connect + POST /v1/control), a one-query batch every 200 ms, a TCP
vehicle's round trip every 10 ms, each bad request's answer (4xx or closed)
and the server's RSS.

Exit 1 when a target is missed: fresh clients and one-query batches
answered within 1 s, slices 200 or 503 busy, TCP round trips under 100 ms, RSS growth under 40 MiB, every bad request
answered 4xx or closed within 2 s, the hostile names answered and kept as
text (the page forbids inline script). Every loop is bounded by --seconds; all
sockets are on 127.0.0.1."""
import argparse
import json
import os
import re
import resource
import socket
import struct
import subprocess
import sys
import threading
import time

STOP = threading.Event()
T0 = time.time()


def rss_kb(pid):
    with open("/proc/%d/status" % pid) as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    return 0


def connect(port, timeout=5.0):
    s = socket.create_connection(("127.0.0.1", port), timeout=timeout)
    s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    return s


def read_status(s, deadline_s):
    """The status code of the answer, or 0 when closed without one; None on
    a timeout."""
    s.settimeout(deadline_s)
    data = b""
    try:
        while b"\r\n" not in data:
            chunk = s.recv(4096)
            if not chunk:
                break
            data += chunk
    except socket.timeout:
        return None
    except OSError:
        return 0
    m = re.match(rb"HTTP/1\.[01] (\d{3})", data)
    return int(m.group(1)) if m else 0


def post(path, body, extra=b""):
    return (b"POST " + path + b" HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n" +
            extra + b"Content-Length: " + str(len(body)).encode() + b"\r\n\r\n" + body)


def idle(port, n, held):
    for _ in range(n):
        try:
            held.append(connect(port))
        except OSError:
            pass
    STOP.wait()


def slowloris(port, n, stats):
    conns = []
    while not STOP.is_set():
        while len(conns) < n and not STOP.is_set():
            try:
                s = connect(port)
                s.sendall(b"POST /v1/control HTTP/1.1\r\nHost: x\r\n")
                conns.append(s)
            except OSError:
                time.sleep(0.05)
                break
        for s in list(conns):
            try:
                s.send(b"X")
            except OSError:
                stats["slowloris_cut"] += 1
                conns.remove(s)
                s.close()
        STOP.wait(1.0)
    for s in conns:
        s.close()


def flood(port, n, held, stats):
    for _ in range(n):
        if STOP.is_set():
            break
        try:
            held.append(connect(port, timeout=1.0))
        except OSError:
            stats["flood_refused"] += 1
    STOP.wait()


BAD = {
    "chunked": lambda: (b"POST /v1/control HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: chunked\r\n"
                        b"\r\n14\r\n" + b"{\"x\":[0,0,0,0,0,0]}" + b"\r\n0\r\n\r\n"),
    "gzip": lambda: post(b"/v1/control", b"\x1f\x8b" + b"\0" * 1000,
                         b"Content-Encoding: gzip\r\n"),
    "lengthless": lambda: b"POST /v1/control HTTP/1.1\r\nHost: x\r\n\r\n" + b"{" * 1000,
    "huge_length": lambda: (b"POST /v1/control HTTP/1.1\r\nHost: x\r\nContent-Length: "
                            b"104857600\r\n\r\n{\"x\":"),
    "header_flood": lambda: (b"GET /healthz HTTP/1.1\r\nHost: x\r\n" +
                             b"".join(b"X-F-%d: %s\r\n" % (i, b"y" * 64) for i in range(16000)) +
                             b"\r\n"),
    # Issue 29: ambiguous requests (400), deep nesting (400), and a body over
    # the limit written whole before the answer is read (413, not a reset).
    "duplicate_key": lambda: post(b"/v1/control",
                                  b'{"x":[0,0,0,0,0,0],"x":[9,9,9,9,9,9]}'),
    "obs_fold": lambda: post(b"/v1/control", b'{"x":[0,0,0,0,0,0]}', b"X-A: a\r\n b\r\n"),
    "no_host": lambda: (b"POST /v1/control HTTP/1.1\r\nContent-Length: 19\r\n\r\n"
                        b'{"x":[0,0,0,0,0,0]}'),
    "double_length": lambda: post(b"/v1/control", b'{"x":[0,0,0,0,0,0]}',
                                  b"Content-Length: 19\r\n"),
    "deep_nesting": lambda: post(b"/v1/control", b"[" * 60000),
    "whole_body_over_limit": lambda: post(b"/v1/control", b" " * (5 << 20)),
}


def bad_requests(port, results):
    kinds = list(BAD)
    k = 0
    while not STOP.is_set():
        kind = kinds[k % len(kinds)]
        k += 1
        t0 = time.perf_counter()
        status = None
        try:
            s = connect(port)
            try:
                s.sendall(BAD[kind]())
            except OSError:
                pass  # cut off mid-send: closed
            status = read_status(s, 5.0)
            s.close()
        except OSError:
            status = 0
        results.append({"kind": kind, "status": status, "seconds": time.perf_counter() - t0,
                        "at": time.time() - T0})
        STOP.wait(0.1)


def far_batches(port, results):
    body = json.dumps({"queries": [{"x": [40, -40, 40, 30, -30, 30], "mode": "nearest"}] *
                       10000}).encode()
    while not STOP.is_set():
        t0 = time.perf_counter()
        try:
            s = connect(port, timeout=10)
            s.sendall(post(b"/v1/control/batch", body))
            status = read_status(s, 10.0)
            s.close()
        except OSError:
            status = 0
        results.append({"status": status, "seconds": time.perf_counter() - t0})
        STOP.wait(2.0)


SLICE = (b"GET /v1/slice?axes=0,1&at=0,0,0,0,0,0&lo=-1.5,-1.5&hi=1.5,1.5&res=300 HTTP/1.1\r\n"
         b"Host: soak\r\n\r\n")


def slice_flood(port, results):
    """24 slices of 300 x 300 states at once, again and again (issue 29, item 6);
    their answers, 0.5 MB each, are kept small enough not to mask the RSS check."""
    while not STOP.is_set():
        conns = []
        for _ in range(24):
            try:
                s = connect(port, timeout=10)
                s.sendall(SLICE)
                conns.append(s)
            except OSError:
                pass
        for s in conns:
            try:
                results.append(read_status(s, 10.0))
            except OSError:
                results.append(0)
            s.close()


def fresh_post(port, path, body):
    """One POST on a new connection: (status or None, seconds)."""
    t0 = time.perf_counter()
    try:
        s = connect(port, timeout=5)
        s.sendall(post(path, body, b"Connection: close\r\n"))
        status = read_status(s, 5.0)
        s.close()
    except OSError:
        status = None
    return status, time.perf_counter() - t0


def small_batches(port, results):
    """A one-query batch every 0.2 s, timed: the slices must not hold it up."""
    body = b"{\"queries\":[{\"x\":[0.5,-0.3,0.2,0,0,0]}]}"
    while not STOP.is_set():
        status, seconds = fresh_post(port, b"/v1/control/batch", body)
        results.append({"status": status, "seconds": seconds})
        STOP.wait(0.2)


HOSTILE_NAMES = ["<img src=x onerror=document.title='pwned'>", '"><svg onload=document.title=1>',
                 "a'b\"c<d>&e"]


def hostile_names(port, results):
    """Issue 29, item 1: names that are markup, sent as any API client could."""
    k = 0
    while not STOP.is_set():
        name = HOSTILE_NAMES[k % len(HOSTILE_NAMES)]
        k += 1
        body = json.dumps({"x": [0.1, 0, 0, 0, 0, 0], "vehicle": name}).encode()
        status, _ = fresh_post(port, b"/v1/control", body)
        results.append(status)
        STOP.wait(0.5)


def get(port, path):
    """GET on a new connection: (head, body), or (None, None)."""
    try:
        s = connect(port, timeout=5)
        s.sendall(b"GET " + path + b" HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n")
        data = b""
        while True:
            chunk = s.recv(65536)
            if not chunk:
                break
            data += chunk
        s.close()
    except OSError:
        return None, None
    head, _, body = data.partition(b"\r\n\r\n")
    return head.decode("latin-1"), body


def page_is_safe(port):
    """The page forbids inline script, and the names come back as JSON strings
    exactly as sent (the page writes them as text: tests/ground_station_test.sh)."""
    head, _ = get(port, b"/")
    script = re.search(r"(?im)^content-security-policy:.*?script-src ([^;\r\n]*)", head or "")
    if not script or script.group(1).split() != ["'self'"]:
        return False
    _, body = get(port, b"/v1/vehicles")
    try:
        names = json.dumps(json.loads(body))
    except (TypeError, ValueError):
        return False
    return all(json.dumps(n) in names for n in HOSTILE_NAMES)


def dribbler(port):
    try:
        s = connect(port)
        while not STOP.is_set():
            s.send(b"F")
            STOP.wait(2.0)
    except OSError:
        pass


def fresh_clients(port, results):
    body = b"{\"x\":[0.5,-0.3,0.2,0,0,0]}"
    while not STOP.is_set():
        status, seconds = fresh_post(port, b"/v1/control", body)
        results.append({"status": status, "seconds": seconds, "at": time.time() - T0})
        STOP.wait(0.2)


def vehicle(port, rtts, errors):
    try:
        s = connect(port)
    except OSError:
        errors.append("connect")
        return
    i = 0
    while not STOP.is_set():
        frame = struct.pack("<II7d", 0x51504D46, i, 0.5, -0.3, 0.2, 0, 0, 0, 0.1)
        t0 = time.perf_counter()
        try:
            s.sendall(frame)
            data = b""
            s.settimeout(2.0)
            while len(data) < 72:
                chunk = s.recv(72 - len(data))
                if not chunk:
                    raise OSError("closed")
                data += chunk
        except OSError as e:
            errors.append(str(e))
            try:
                s = connect(port)
            except OSError:
                pass
            continue
        rtts.append(time.perf_counter() - t0)
        i += 1
        STOP.wait(0.01)


def percentile(values, q):
    v = sorted(values)
    return v[min(len(v) - 1, int(q * len(v)))] if v else None


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--flatmpc", default="build/app/flatmpc")
    ap.add_argument("--store", default="data/paper.fmpc")
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--json", help="write the figures here too")
    a = ap.parse_args()
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    resource.setrlimit(resource.RLIMIT_NOFILE, (max(soft, min(hard, 8192)), hard))

    def limited():
        resource.setrlimit(resource.RLIMIT_NOFILE, (1024, 1024))

    server = subprocess.Popen([a.flatmpc, "serve", "--store", a.store, "--http", "127.0.0.1:0",
                               "--tcp", "127.0.0.1:0"], stdout=subprocess.PIPE,
                              stderr=subprocess.DEVNULL, text=True, preexec_fn=limited)
    line = ""
    deadline = time.time() + 60
    while time.time() < deadline and "tcp://" not in line:
        line = server.stdout.readline()
        if not line and server.poll() is not None:
            sys.exit("attack_soak.py: the server did not start")
    http = int(re.search(r"http://[0-9.]+:(\d+)", line).group(1))
    tcp = int(re.search(r"tcp://[0-9.]+:(\d+)", line).group(1))
    time.sleep(0.5)
    rss0 = rss_kb(server.pid)

    stats = {"slowloris_cut": 0, "flood_refused": 0}
    held_idle, held_flood = [], []
    bad, batches, fresh, rtts, vehicle_errors = [], [], [], [], []
    slices, small, named = [], [], []
    threads = [
        threading.Thread(target=idle, args=(http, 300, held_idle)),
        threading.Thread(target=slowloris, args=(http, 80, stats)),
        threading.Thread(target=flood, args=(http, 1100, held_flood, stats)),
        threading.Thread(target=bad_requests, args=(http, bad)),
        threading.Thread(target=far_batches, args=(http, batches)),
        threading.Thread(target=slice_flood, args=(http, slices)),
        threading.Thread(target=small_batches, args=(http, small)),
        threading.Thread(target=dribbler, args=(tcp,)),
        threading.Thread(target=hostile_names, args=(http, named)),
        threading.Thread(target=fresh_clients, args=(http, fresh)),
        threading.Thread(target=vehicle, args=(tcp, rtts, vehicle_errors)),
    ]
    for t in threads:
        t.daemon = True
        t.start()
    rss_max = rss0
    t_end = time.time() + a.seconds
    while time.time() < t_end:
        time.sleep(1.0)
        rss_max = max(rss_max, rss_kb(server.pid))
    STOP.set()
    for t in threads:
        t.join(timeout=15)
    for s in held_idle + held_flood:
        s.close()
    alive = server.poll() is None
    safe_page = alive and page_is_safe(http)
    server.terminate()
    server.wait(timeout=30)

    fresh_times = [r["seconds"] for r in fresh if r["status"] == 200]
    fresh_failed = sum(1 for r in fresh if r["status"] != 200)
    bad_by_kind = {"slowest": sorted(bad, key=lambda r: -r["seconds"])[:3]}
    for r in bad:
        k = bad_by_kind.setdefault(r["kind"], {"sent": 0, "statuses": {}, "max_seconds": 0.0})
        k["sent"] += 1
        key = str(r["status"])
        k["statuses"][key] = k["statuses"].get(key, 0) + 1
        k["max_seconds"] = max(k["max_seconds"], r["seconds"])
    bad_ok = all(r["status"] is not None and (r["status"] == 0 or 400 <= r["status"] < 500) and
                 r["seconds"] < 2.0 for r in bad)
    report = {
        "seconds": a.seconds,
        "server_alive_at_end": alive,
        "fresh_http": {"answered": len(fresh_times), "failed": fresh_failed,
                       "slowest": sorted(fresh, key=lambda r: -r["seconds"])[:3],
                       "median_s": percentile(fresh_times, 0.5),
                       "max_s": max(fresh_times) if fresh_times else None},
        "tcp_vehicle": {"round_trips": len(rtts), "errors": len(vehicle_errors),
                        "p50_ms": (percentile(rtts, 0.5) or 0) * 1e3,
                        "p99_ms": (percentile(rtts, 0.99) or 0) * 1e3,
                        "max_ms": max(rtts) * 1e3 if rtts else None},
        "rss_kb": {"start": rss0, "max": rss_max, "growth": rss_max - rss0},
        "bad_requests": bad_by_kind,
        "far_batches": {"sent": len(batches),
                        "statuses": sorted({str(r["status"]) for r in batches}),
                        "max_seconds": max((r["seconds"] for r in batches), default=None)},
        "slice_flood": {"sent": len(slices),
                        "statuses": {str(k): slices.count(k) for k in sorted(set(slices))}},
        "one_query_batches": {"sent": len(small),
                              "failed": sum(1 for r in small if r["status"] != 200),
                              "max_s": max((r["seconds"] for r in small), default=None)},
        "slowloris_cut": stats["slowloris_cut"],
        "flood_refused_by_the_kernel": stats["flood_refused"],
        "idle_held": len(held_idle), "flood_held": len(held_flood),
        "load_average": os.getloadavg()[0],
    }
    checks = {
        "server alive": alive,
        "fresh clients answered within 1 s": fresh_failed == 0 and bool(fresh_times) and
        max(fresh_times) < 1.0,
        "TCP round trips under 100 ms": bool(rtts) and not vehicle_errors and max(rtts) < 0.1,
        "RSS growth under 40 MiB": rss_max - rss0 < 40 * 1024,
        "one-query batches answered within 1 s under a slice flood (issue 29)": bool(small) and
        all(r["status"] == 200 and r["seconds"] < 1.0 for r in small),
        "slices answered 200 or 503 busy": bool(slices) and set(slices) <= {200, 503},
        "bad requests answered 4xx or closed within 2 s": bad_ok,
        "ambiguous requests answered 400 (issue 29)": all(
            r["status"] == 400 for r in bad
            if r["kind"] in ("duplicate_key", "obs_fold", "no_host", "double_length",
                             "deep_nesting")),
        "hostile vehicle names answered 200, stored as text, the page without inline script "
        "(issue 29)": bool(named) and set(named) == {200} and safe_page,
        "a whole body over the limit reads its 413 (issue 29)": all(
            r["status"] == 413 for r in bad if r["kind"] == "whole_body_over_limit"),
    }
    report["checks"] = checks
    text = json.dumps(report, indent=1)
    print(text)
    if a.json:
        with open(a.json, "w") as f:
            f.write(text + "\n")
    failed = [k for k, v in checks.items() if not v]
    if failed:
        print("attack_soak.py: FAILED: " + "; ".join(failed), file=sys.stderr)
        sys.exit(1)
    print("attack_soak.py: all checks passed")


if __name__ == "__main__":
    main()

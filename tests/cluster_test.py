#!/usr/bin/env python3
"""scripts/cluster.sh under failure (issue 18): 3 replicas behind nginx.

  - HTTP load from 4 connections while one replica is SIGKILLed: no request fails,
    and the supervisor brings the replica back;
  - a vehicle flying over TCP through nginx while its replica is SIGKILLed: every
    step is answered (the client reconnects and sends the frame again);
  - a vehicle at 10 Hz over TCP and over HTTP while a replica is SIGSTOPped,
    and while nginx is SIGKILLed and restarted: no step goes unanswered;
  - a rolling reload to another store under batch load: no request fails and every
    batch is answered wholly by one store (each answer equals `flatmpc eval`'s on
    one store or the other, never a mixture).

Usage: cluster_test.py FLATMPC_BINARY CONFIG: the stores are built from CONFIG with
Np = 2 (fast), the second with R times 4. Exit 77 (ctest: skipped) without nginx.
Every loop is bounded in count and in time; servers listen on 127.0.0.1 only.
"""
import http.client
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import unittest
import urllib.request

HERE = os.path.dirname(os.path.abspath(__file__))
CLUSTER = os.path.join(os.path.dirname(HERE), "scripts", "cluster.sh")
FLATMPC = None
STORE = None  # every cluster starts with it
OTHER_STORE = None  # the rolling reload's new store: other answers
CONFIG = None  # the problem (the vehicle's model)


def get_json(endpoint, path):
    with urllib.request.urlopen(f"http://{endpoint}{path}", timeout=5) as r:
        return json.loads(r.read())


def tcp_frames(endpoint):
    """Frames a replica has answered, from its /metrics."""
    with urllib.request.urlopen(f"http://{endpoint}/metrics", timeout=5) as r:
        text = r.read().decode()
    return sum(int(float(line.split()[-1])) for line in text.splitlines()
               if line.startswith("flatmpc_tcp_frames_total"))


def runs_in(pid, rundir):
    """True when process pid is alive and its command line names rundir."""
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            return rundir.encode() in f.read()
    except OSError:
        return False


def states(n, seed):
    rng = random.Random(seed)
    return [[rng.uniform(-0.6, 0.6) for _ in range(3)] + [rng.uniform(-0.4, 0.4) for _ in range(3)]
            for _ in range(n)]


def eval_answers(store, queries):
    """`flatmpc eval`'s answer to each query: the oracle of a replica's answer."""
    lines = "".join(json.dumps(q) + "\n" for q in queries)
    r = subprocess.run([FLATMPC, "eval", "--store", store], input=lines, capture_output=True,
                       text=True, timeout=60, check=True)
    return [json.loads(line) for line in r.stdout.splitlines()]


class Load:
    """C threads, each on one keep-alive connection to the front, POSTing
    body(k, i) for request i of thread k until stop() or `limit` requests or
    `seconds`; check(answer) names what is wrong with a 200 answer, or None."""

    def __init__(self, endpoint, body, path, check=lambda a: None, connections=4, limit=20000,
                 seconds=30.0):
        host, port = endpoint.rsplit(":", 1)
        self.host, self.port = host, int(port)
        self.body, self.path, self.check = body, path, check
        self.connections, self.limit, self.seconds = connections, limit, seconds
        self.ok = 0
        self.failures = []
        self.answers = []
        self.lock = threading.Lock()
        self.done = threading.Event()
        self.threads = [threading.Thread(target=self.run, args=(k,)) for k in range(connections)]

    def run(self, k):
        deadline = time.monotonic() + self.seconds
        conn = http.client.HTTPConnection(self.host, self.port, timeout=10)
        for i in range(self.limit):
            if self.done.is_set() or time.monotonic() > deadline:
                break
            try:
                conn.request("POST", self.path, self.body(k, i),
                             {"Content-Type": "application/json"})
                r = conn.getresponse()
                text = r.read()
                if r.status != 200:
                    raise RuntimeError(f"status {r.status}: {text[:200]!r}")
                answer = json.loads(text)
                wrong = self.check(answer)
                if wrong:
                    raise RuntimeError(wrong)
                with self.lock:
                    self.ok += 1
                    self.answers.append(answer)
            except Exception as e:  # every kind of failure is counted, none stops the load
                with self.lock:
                    self.failures.append(f"thread {k} request {i}: {type(e).__name__}: {e}")
                conn.close()
                conn = http.client.HTTPConnection(self.host, self.port, timeout=10)
        conn.close()

    def start(self):
        for t in self.threads:
            t.start()
        return self

    def stop(self):
        self.done.set()
        for t in self.threads:
            t.join(60)

    def wait_for(self, count, seconds=20.0):
        deadline = time.monotonic() + seconds
        while self.ok < count and time.monotonic() < deadline and not self.failures:
            time.sleep(0.01)


class ClusterTest(unittest.TestCase):
    def setUp(self):
        self.dir = tempfile.mkdtemp(prefix="flatmpc-cluster-")
        self.start_cluster(STORE)

    def tearDown(self):
        r = subprocess.run([CLUSTER, "stop", "--dir", self.rundir], capture_output=True, text=True,
                           timeout=60)
        self.assertEqual(r.returncode, 0, r.stderr)
        for pid in [self.cluster["nginx_pid"]] + [x["pid"] for x in self.cluster["replicas"]]:
            self.assertFalse(runs_in(pid, self.rundir), f"pid {pid} still running after stop")
        shutil.rmtree(self.dir, ignore_errors=True)

    def start_cluster(self, store):
        self.rundir = os.path.join(self.dir, "run")
        r = subprocess.run([CLUSTER, "start", "--replicas", "3", "--store", store, "--http",
                            "127.0.0.1:0", "--tcp", "127.0.0.1:0", "--dir", self.rundir,
                            "--flatmpc", FLATMPC], capture_output=True, text=True, timeout=120)
        self.assertEqual(r.returncode, 0, r.stdout + r.stderr)
        with open(os.path.join(self.rundir, "cluster.json")) as f:
            self.cluster = json.load(f)
        self.assertEqual(len(self.cluster["replicas"]), 3)

    def cluster_json(self):
        with open(os.path.join(self.rundir, "cluster.json")) as f:
            return json.load(f)

    def wait_restarted(self, k, old_pid):
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            c = self.cluster_json()
            r = c["replicas"][k]
            if r["pid"] != old_pid and r["restarts"] >= 1:
                try:
                    if get_json(r["http"], "/healthz")["status"] == "ok":
                        return c
                except OSError:
                    pass
            time.sleep(0.05)
        self.fail(f"replica {k} was not restarted within 30 s")

    def test_http_load_survives_a_replica_killed(self):
        xs = states(500, seed=1)
        body = lambda k, i: json.dumps({"x": xs[(k * 131 + i) % len(xs)], "mode": "nearest"})
        check = lambda a: None if "u" in a and "region" in a else f"not a control: {a}"
        load = Load(self.cluster["http"], body, "/v1/control", check).start()
        try:
            load.wait_for(500)
            victim = self.cluster["replicas"][1]
            os.kill(victim["pid"], signal.SIGKILL)
            before = load.ok
            load.wait_for(before + 2000)
            after = self.wait_restarted(1, victim["pid"])
            load.wait_for(load.ok + 500)
        finally:
            load.stop()
        self.assertEqual(load.failures, [], f"{len(load.failures)} failed of {load.ok}")
        self.assertGreater(before, 0)
        self.assertGreater(load.ok, before + 2000, "the load stopped after the kill")
        self.assertEqual(after["replicas"][1]["http"], victim["http"], "restarted on its port")

    def test_vehicle_over_tcp_flies_every_step_while_its_replica_dies(self):
        steps = 60
        sim = self.fly("tcp", steps, 20)
        carrier = self.carrier_of_frames(sim)
        victim = self.cluster["replicas"][carrier]
        read_at = time.monotonic()
        frames_before = tcp_frames(victim["http"])
        os.kill(victim["pid"], signal.SIGKILL)
        # The vehicle may fly a step or more on the victim between the read and the kill
        # (one every 50 ms at 20 Hz; a loaded CI machine can delay the kill).
        slipped = int((time.monotonic() - read_at) / 0.05) + 1
        self.assert_flew_every_step(sim, steps)
        self.assertLess(frames_before, steps, "the replica was killed after the flight")
        others = sum(tcp_frames(r["http"]) for k, r in enumerate(self.cluster["replicas"])
                     if k != carrier)
        self.assertGreaterEqual(others, steps - frames_before - slipped,
                                "the rest flew on another replica")
        self.wait_restarted(carrier, victim["pid"])

    def fly(self, scheme, steps, rate):
        """The vehicle through the front at `rate` Hz (a 0.5 s deadline a step)."""
        return subprocess.Popen([FLATMPC, "sim", "--server", f"{scheme}://{self.cluster[scheme]}",
                                 "--steps", str(steps), "--rate", str(rate), "--json",
                                 "--config", CONFIG],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    def assert_flew_every_step(self, sim, steps):
        try:
            out, err = sim.communicate(timeout=60)
        finally:
            if sim.poll() is None:
                sim.kill()
                sim.communicate()
        self.assertEqual(sim.returncode, 0, err)
        summary = json.loads(out)
        self.assertEqual(summary["steps"], steps)
        self.assertTrue(summary["complete"])
        self.assertEqual(summary["unanswered"], 0, err)

    def carrier_of_frames(self, sim):
        """The replica whose TCP frame count moves: the vehicle's."""
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and sim.poll() is None:
            moving = [k for k, r in enumerate(self.cluster["replicas"])
                      if tcp_frames(r["http"]) >= 3]
            if moving:
                return moving[0]
            time.sleep(0.05)
        sim.kill()
        self.fail(f"no replica answered the vehicle's frames: {sim.communicate()[1]}")

    def test_vehicle_at_10hz_loses_no_step_while_a_replica_hangs(self):
        # Issue 29, item 4: a SIGSTOPped replica accepts connections (its
        # kernel does) and answers nothing. Over TCP the vehicle's client
        # sends the frame again on a new connection after 0.1 s; over HTTP
        # nginx gives up on the replica after 100 ms and asks the next.
        steps = 30
        for scheme in ("tcp", "http"):
            with self.subTest(scheme=scheme):
                sim = self.fly(scheme, steps, 10)
                victim = self.cluster["replicas"][
                    self.carrier_of_frames(sim) if scheme == "tcp" else 0]
                os.kill(victim["pid"], signal.SIGSTOP)
                try:
                    time.sleep(1.5)
                finally:
                    os.kill(victim["pid"], signal.SIGCONT)
                self.assert_flew_every_step(sim, steps)

    def test_vehicle_at_10hz_loses_no_step_while_nginx_restarts(self):
        # SIGKILL of nginx's master: the supervisor stops its orphaned
        # workers (every connection drops) and starts it again on the same
        # ports; the client connects again within its deadline.
        steps = 30
        for scheme in ("tcp", "http"):
            with self.subTest(scheme=scheme):
                sim = self.fly(scheme, steps, 10)
                time.sleep(1.0)
                nginx = self.cluster_json()["nginx_pid"]
                os.kill(nginx, signal.SIGKILL)
                self.assert_flew_every_step(sim, steps)
                deadline = time.monotonic() + 10
                while self.cluster_json()["nginx_pid"] == nginx and time.monotonic() < deadline:
                    time.sleep(0.05)
                self.assertNotEqual(self.cluster_json()["nginx_pid"], nginx, "nginx came back")

    def test_rolling_reload_under_load_answers_every_batch_from_one_store(self):
        other = OTHER_STORE
        batches = [[{"x": x, "mode": "nearest"} for x in states(20, seed=100 + b)]
                   for b in range(8)]
        want_a = [eval_answers(STORE, q) for q in batches]
        want_b = [eval_answers(other, q) for q in batches]
        for a, b in zip(want_a, want_b):
            self.assertNotEqual(a, b, "the two stores must answer these batches differently")
        seen = {"a": 0, "b": 0}

        def check(answer, k_i):
            b = k_i % len(batches)
            got = answer["results"]
            if got == want_a[b]:
                seen["a"] += 1
            elif got == want_b[b]:
                seen["b"] += 1
            else:
                return f"batch {b}: answered by neither store alone (mixed)"
            return None

        sent = {}  # the batch each load thread sent last

        def body(k, i):
            b = (k + i) % len(batches)
            sent[threading.get_ident()] = b
            return json.dumps({"queries": batches[b]})

        load = Load(self.cluster["http"], body, "/v1/control/batch",
                    lambda a: check(a, sent[threading.get_ident()])).start()
        try:
            load.wait_for(200)
            r = subprocess.run([CLUSTER, "reload", "--dir", self.rundir, "--store", other],
                               capture_output=True, text=True, timeout=300)
            after_reload = load.ok
            load.wait_for(after_reload + 200)
        finally:
            load.stop()
        self.assertEqual(r.returncode, 0, r.stdout + r.stderr)
        self.assertEqual(load.failures, [], f"{len(load.failures)} failed of {load.ok}")
        self.assertGreater(seen["a"], 0)
        self.assertGreater(seen["b"], 0)
        status = subprocess.run([CLUSTER, "status", "--dir", self.rundir], capture_output=True,
                                text=True, timeout=60)
        self.assertEqual(status.returncode, 0, status.stderr)
        served = {r["checksum"] for r in json.loads(status.stdout)["replicas"]}
        built = json.loads(subprocess.run([FLATMPC, "info", "--json", "--store", other],
                                          capture_output=True, text=True, check=True).stdout)
        self.assertEqual(served, {built["checksum"]})

    def test_a_full_batch_passes_the_front(self):
        # 10,000 queries (the API's most): a 1.5 MB body and a 3.7 MB answer,
        # both past nginx's memory buffers, so through its temporary files.
        queries = [{"x": x, "mode": "nearest"} for x in states(10000, seed=7)]
        host, port = self.cluster["http"].rsplit(":", 1)
        conn = http.client.HTTPConnection(host, int(port), timeout=60)
        conn.request("POST", "/v1/control/batch", json.dumps({"queries": queries}),
                     {"Content-Type": "application/json"})
        r = conn.getresponse()
        body = r.read()
        conn.close()
        self.assertEqual(r.status, 200, body[:300])
        results = json.loads(body)["results"]
        self.assertEqual(len(results), len(queries))
        self.assertEqual(results[:50], eval_answers(STORE, queries[:50]))

    def test_reload_refuses_a_bad_store_and_touches_no_replica(self):
        bad = os.path.join(self.dir, "bad.fmpc")
        with open(bad, "wb") as f:
            f.write(b"not a store")
        r = subprocess.run([CLUSTER, "reload", "--dir", self.rundir, "--store", bad],
                           capture_output=True, text=True, timeout=60)
        self.assertEqual(r.returncode, 1)
        self.assertIn("not a store", r.stderr)
        status = json.loads(subprocess.run([CLUSTER, "status", "--dir", self.rundir],
                                           capture_output=True, text=True).stdout)
        want = json.loads(subprocess.run([FLATMPC, "info", "--json", "--store", STORE],
                                         capture_output=True, text=True).stdout)["checksum"]
        self.assertEqual({x["checksum"] for x in status["replicas"]}, {want})

    def test_start_refuses_a_second_cluster_in_the_same_dir(self):
        r = subprocess.run([CLUSTER, "start", "--replicas", "1", "--store", STORE, "--http",
                            "127.0.0.1:0", "--tcp", "127.0.0.1:0", "--dir", self.rundir,
                            "--flatmpc", FLATMPC], capture_output=True, text=True, timeout=60)
        self.assertEqual(r.returncode, 1)
        self.assertIn("already running", r.stderr)


def build_stores(config_path, workdir):
    global STORE, OTHER_STORE
    with open(config_path) as f:
        config = json.load(f)
    config["mpc"]["Np"] = 2
    paths = []
    for name, r_scale in (("a", 1.0), ("b", 4.0)):
        c = json.loads(json.dumps(config))
        c["name"] = f"cluster_test_{name}"
        c["mpc"]["R"] = [r * r_scale for r in c["mpc"]["R"]]
        with open(os.path.join(workdir, f"{name}.json"), "w") as f:
            json.dump(c, f)
        out = os.path.join(workdir, f"{name}.fmpc")
        subprocess.run([FLATMPC, "build", "--config", os.path.join(workdir, f"{name}.json"),
                        "--out", out], check=True, capture_output=True, timeout=300)
        paths.append(out)
    STORE, OTHER_STORE = paths


def main():
    global FLATMPC, CONFIG
    if len(sys.argv) < 3:
        print("usage: cluster_test.py FLATMPC_BINARY CONFIG", file=sys.stderr)
        return 2
    FLATMPC, CONFIG = os.path.abspath(sys.argv[1]), os.path.abspath(sys.argv[2])
    nginx = shutil.which("nginx") or ("/usr/sbin/nginx" if os.path.exists("/usr/sbin/nginx")
                                       else None)
    if nginx is None or not os.path.exists("/usr/lib/nginx/modules/ngx_stream_module.so"):
        print("SKIP: nginx or libnginx-mod-stream is not installed (scripts/setup.sh installs "
              "them)")
        return 77
    workdir = tempfile.mkdtemp(prefix="flatmpc-cluster-stores-")
    try:
        build_stores(sys.argv[2], workdir)
        # Names of tests after CONFIG run those alone (python3 cluster_test.py B C ClusterTest.x).
        prog = unittest.main(argv=[sys.argv[0], "-v", *sys.argv[3:]], exit=False)
    finally:
        shutil.rmtree(workdir, ignore_errors=True)
    return 0 if prog.result.wasSuccessful() else 1


if __name__ == "__main__":
    sys.exit(main())

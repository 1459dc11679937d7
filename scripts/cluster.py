#!/usr/bin/env python3
"""Replicas of `flatmpc serve` behind one nginx (issue 18); run it as scripts/cluster.sh.

  start  --replicas N --store S --http HOST:PORT --tcp HOST:PORT --dir RUNDIR
  reload --dir RUNDIR --store NEW
  status --dir RUNDIR
  stop   --dir RUNDIR

`start` spawns a supervisor (a detached process, its pid in RUNDIR/supervisor.pid)
that starts N replicas on free loopback ports and one nginx with a config of its
own (RUNDIR/nginx/nginx.conf, run as the current user, no system service
touched), restarts a replica or nginx that dies, and on SIGTERM stops them all.
Every path the cluster writes is under RUNDIR. Each replica serves
RUNDIR/replica-K/store.fmpc, a symbolic link to the store: `reload` points the
links at the new store one replica at a time, sends SIGHUP and waits for the new
checksum on that replica's GET /v1/store before it goes on, so a replica that
is reloading is never the last one serving, and a restarted replica loads the
store its link names. Answers are pure functions of the store, so nginx may
send a request again to another replica when one dies (see the config).
"""
import argparse
import ctypes
import grp
import json
import os
import pwd
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
STREAM_MODULE = "/usr/lib/nginx/modules/ngx_stream_module.so"
LISTEN_LINE = "flatmpc serve: "


class ClusterError(Exception):
    pass


# ---------------------------------------------------------------- helpers


def log(msg):
    print(f"cluster: {msg}", flush=True)


def parse_listen_line(line):
    """(http, tcp) HOST:PORT pair from serve's banner line
    ("flatmpc serve: S on http://H:P, tcp://H:Q (...)"), or None for any other line."""
    if not line.startswith(LISTEN_LINE) or "http://" not in line or "tcp://" not in line:
        return None
    http = line.split("http://")[1].split(",")[0].strip()
    tcp = line.split("tcp://")[1].split()[0].strip()
    return http, tcp


def parse_endpoint(text, what):
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or int(port) > 65535:
        raise ClusterError(f"{what}: '{text}' is not HOST:PORT (port 0: a free one)")
    return host, int(port)


def free_port(host):
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def http_get(endpoint, path, timeout=1.0):
    """The body of GET http://endpoint/path as text, or None when it fails."""
    try:
        with urllib.request.urlopen(f"http://{endpoint}{path}", timeout=timeout) as r:
            return r.read().decode()
    except (OSError, urllib.error.URLError, ValueError):
        return None


def tcp_accepts(endpoint, timeout=1.0):
    host, port = endpoint.rsplit(":", 1)
    try:
        with socket.create_connection((host, int(port)), timeout=timeout):
            return True
    except OSError:
        return False


def alive(pid):
    try:
        os.kill(pid, 0)
    except (ProcessLookupError, PermissionError):
        return False
    try:  # a zombie is dead
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def send(pid, sig):
    """Signals pid; False when it has exited meanwhile (never an exception)."""
    try:
        os.kill(pid, sig)
        return True
    except ProcessLookupError:
        return False


def ours(pid, rundir):
    """True when pid is alive and its command line names rundir: a pid file
    never makes this script signal a process it did not start."""
    if not pid or not alive(pid):
        return False
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            return rundir.encode() in f.read()
    except OSError:
        return False


def parent_of(pid):
    try:
        with open(f"/proc/{pid}/stat") as f:
            return int(f.read().rsplit(")", 1)[1].split()[1])
    except (OSError, ValueError, IndexError):
        return None


def processes_naming(rundir, executables):
    """Live processes whose binary is one of executables and whose command
    line names rundir: what a cluster in rundir started, and nothing else."""
    found = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit() or int(entry) == os.getpid():
            continue
        try:
            exe = os.path.realpath(f"/proc/{entry}/exe")
        except OSError:
            continue
        if exe in executables and ours(int(entry), rundir):
            found.append(int(entry))
    return found


def read_pid(path):
    try:
        with open(path) as f:
            return int(f.read().strip())
    except (OSError, ValueError):
        return None


def write_atomic(path, text):
    tmp = f"{path}.tmp{os.getpid()}"
    with open(tmp, "w") as f:
        f.write(text)
    os.replace(tmp, path)


def point_link(link, target):
    tmp = f"{link}.tmp{os.getpid()}"
    if os.path.lexists(tmp):
        os.unlink(tmp)
    os.symlink(target, tmp)
    os.replace(tmp, link)


def store_checksum(flatmpc, store):
    """The store's checksum from `flatmpc info --json`; refuses a bad file."""
    r = subprocess.run([flatmpc, "info", "--json", "--store", store], capture_output=True,
                       text=True, timeout=120)
    if r.returncode != 0:
        raise ClusterError(f"{store} is not a store flatmpc can load: {r.stderr.strip()}")
    return json.loads(r.stdout)["checksum"]


def find_flatmpc(given):
    for candidate in [given, os.environ.get("FLATMPC"), os.path.join(ROOT, "build/app/flatmpc"),
                      shutil.which("flatmpc")]:
        if candidate and os.access(candidate, os.X_OK):
            return os.path.abspath(candidate)
    raise ClusterError("no flatmpc binary: build the project (README) or pass --flatmpc PATH")


def find_nginx():
    path = shutil.which("nginx") or ("/usr/sbin/nginx" if os.access("/usr/sbin/nginx", os.X_OK)
                                      else None)
    if not path:
        raise ClusterError("nginx is not installed (scripts/setup.sh installs nginx and "
                           "libnginx-mod-stream)")
    if not os.path.exists(STREAM_MODULE):
        raise ClusterError(f"{STREAM_MODULE} is missing: install libnginx-mod-stream")
    return path


def load_cluster(rundir):
    try:
        with open(os.path.join(rundir, "cluster.json")) as f:
            return json.load(f)
    except (OSError, ValueError):
        raise ClusterError(f"{rundir}/cluster.json is missing or unreadable: no cluster there "
                           "(start one with: cluster.sh start ...)")


# ---------------------------------------------------------------- nginx config

NGINX_CONF = """\
# Written by scripts/cluster.sh start for {rundir}; rewritten at every start.
load_module {module};
{user}daemon off;                      # the cluster's supervisor is its parent
worker_processes {workers};
pid {rundir}/nginx/nginx.pid;
error_log {rundir}/nginx/error.log warn;
events {{ worker_connections 4096; }}

http {{
  access_log off;
  client_body_temp_path {rundir}/nginx/tmp/body;
  proxy_temp_path {rundir}/nginx/tmp/proxy;
  fastcgi_temp_path {rundir}/nginx/tmp/fastcgi;
  uwsgi_temp_path {rundir}/nginx/tmp/uwsgi;
  scgi_temp_path {rundir}/nginx/tmp/scgi;
  # The internet-facing limits: slow and oversized clients end here.
  client_header_timeout 5s;
  client_body_timeout 5s;
  send_timeout 5s;
  keepalive_timeout 30s;
  keepalive_requests 100000;
  client_max_body_size 4m;       # flatmpc serve --max-body
  large_client_header_buffers 4 8k;
  server_tokens off;

  upstream flatmpc_http {{
    # Passive health checks: a replica that fails a request is out for 2 s,
    # then tried again (the supervisor restarts one that died).
{http_servers}
    keepalive 32;                # idle connections kept to the replicas, per worker
    keepalive_timeout 20s;       # under flatmpc serve --idle-timeout (30 s)
    keepalive_requests 100000;
  }}

  server {{
    listen {http_listen};
    proxy_http_version 1.1;      # keep-alive to the replicas
    proxy_set_header Connection "";
    proxy_set_header Host $host;
    proxy_connect_timeout 1s;
    proxy_send_timeout 5s;
    proxy_read_timeout 5s;       # over flatmpc serve --batch-deadline (2 s)
    proxy_next_upstream_tries {tries};

    # The control endpoints are POSTs, but each answer is a pure function of
    # the read-only store: asking another replica again gives the same answer
    # and changes nothing, so retrying a POST (non_idempotent) is safe.
    # One query is answered in well under a millisecond: a replica that has
    # not answered in 100 ms is hung (SIGSTOPped, swapping) and the query
    # goes to the next one, within a vehicle's 0.5 s step (issue 29, item 4);
    # with max_fails=1 the hung replica is then out for fail_timeout.
    location = /v1/control {{
      proxy_pass http://flatmpc_http;
      proxy_connect_timeout 100ms;
      proxy_read_timeout 100ms;
      proxy_send_timeout 100ms;
      proxy_next_upstream error timeout http_502 http_503 non_idempotent;
      proxy_next_upstream_timeout 450ms;
    }}
    location /v1/control {{       # batches: up to --batch-deadline (2 s) each
      proxy_pass http://flatmpc_http;
      proxy_next_upstream error timeout non_idempotent;
    }}
    location / {{
      proxy_pass http://flatmpc_http;
      proxy_next_upstream error timeout;
    }}
  }}
}}

stream {{
  upstream flatmpc_tcp {{
{tcp_servers}
  }}
  server {{
    listen {tcp_listen};
    proxy_pass flatmpc_tcp;
    # A refused connection goes to the next replica at once; a hung replica
    # accepts (its kernel does) but never answers: the vehicle's client sends
    # the frame again on a new connection after --resend-after (0.1 s).
    proxy_connect_timeout 100ms;
    proxy_next_upstream on;      # a replica that refuses the connection: the next one
    proxy_next_upstream_tries {tries};
    proxy_timeout 60s;           # a vehicle silent for 60 s is disconnected (it reconnects)
    tcp_nodelay on;
  }}
}}
"""


def nginx_conf(rundir, http_listen, tcp_listen, replicas, workers):
    servers = lambda key: "\n".join(
        f"    server {r[key]} max_fails=1 fail_timeout=2s;" for r in replicas)
    # Started by root, nginx runs its workers as nobody, who cannot write the
    # temporary files (large batch bodies and answers) under a RUNDIR only
    # root may enter: the workers run as the current user instead.
    user = ""
    if os.geteuid() == 0:
        user = (f"user {pwd.getpwuid(os.geteuid()).pw_name} "
                f"{grp.getgrgid(os.getegid()).gr_name};\n")
    return NGINX_CONF.format(rundir=rundir, module=STREAM_MODULE, workers=workers, user=user,
                             http_listen=http_listen, tcp_listen=tcp_listen,
                             http_servers=servers("http"), tcp_servers=servers("tcp"),
                             tries=len(replicas))


# ---------------------------------------------------------------- the supervisor


class Supervisor:
    """Parent of the replicas and nginx; keeps them running until SIGTERM."""

    def __init__(self, rundir):
        self.rundir = rundir
        with open(os.path.join(rundir, "spec.json")) as f:
            self.spec = json.load(f)
        self.flatmpc = self.spec["flatmpc"]
        self.replicas = []  # {"dir", "http", "tcp", "proc", "restarts", "started"}
        self.nginx = None
        self.endpoints = {}
        self.stopping = False

    # -- replicas

    def serve_command(self, r, http, tcp):
        cmd = [self.flatmpc, "serve", "--store", os.path.join(r["dir"], "store.fmpc"),
               "--http", http, "--tcp", tcp]
        for flag in ("threads", "locator"):
            if self.spec.get(flag):
                cmd += [f"--{flag}", str(self.spec[flag])]
        return cmd

    def spawn_replica(self, r, http, tcp):
        logpath = os.path.join(r["dir"], "serve.log")
        with open(logpath, "a") as logf:
            r["log_from"] = logf.tell()
            r["proc"] = subprocess.Popen(self.serve_command(r, http, tcp), stdin=subprocess.DEVNULL,
                                         stdout=logf, stderr=logf)
        r["started"] = time.monotonic()
        write_atomic(os.path.join(r["dir"], "pid"), f"{r['proc'].pid}\n")

    def wait_replica(self, r, timeout=60.0):
        """Waits until r's flatmpc serve answers /healthz; fills r's endpoints
        from its first line when its ports were 0."""
        logpath = os.path.join(r["dir"], "serve.log")
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if r["proc"].poll() is not None:
                raise ClusterError(f"replica in {r['dir']} exited with {r['proc'].returncode}: "
                                   f"see {logpath}")
            if not r.get("http"):
                with open(logpath) as f:
                    f.seek(r["log_from"])
                    for line in f:
                        endpoints = parse_listen_line(line)
                        if endpoints:
                            r["http"], r["tcp"] = endpoints
            if r.get("http") and http_get(r["http"], "/healthz", 0.5) is not None:
                return
            time.sleep(0.02)
        r["proc"].kill()
        raise ClusterError(f"replica in {r['dir']} did not answer within {timeout:.0f} s: "
                           f"see {logpath}")

    def start_replicas(self):
        """All at once (loading is most of a replica's start), then waits for each."""
        store = os.path.abspath(self.spec["store"])
        for k in range(self.spec["replicas"]):
            d = os.path.join(self.rundir, f"replica-{k}")
            os.makedirs(d, exist_ok=True)
            point_link(os.path.join(d, "store.fmpc"), store)
            r = {"dir": d, "http": None, "tcp": None, "proc": None, "restarts": 0}
            self.replicas.append(r)
            self.spawn_replica(r, "127.0.0.1:0", "127.0.0.1:0")
        for k, r in enumerate(self.replicas):
            self.wait_replica(r)
            log(f"replica {k}: pid {r['proc'].pid}, http {r['http']}, tcp {r['tcp']}")

    # -- nginx

    def launch_nginx(self):
        d = os.path.join(self.rundir, "nginx")
        cmd = [self.spec["nginx"], "-p", d, "-c", os.path.join(d, "nginx.conf"), "-e",
               os.path.join(d, "error.log")]
        with open(os.path.join(d, "stdout.log"), "a") as logf:
            self.nginx = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=logf, stderr=logf)
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline:
            if self.nginx.poll() is not None:
                return False
            if (http_get(self.endpoints["http"], "/healthz", 0.5) is not None
                    and tcp_accepts(self.endpoints["tcp"])):
                return True
            time.sleep(0.05)
        self.nginx.kill()
        self.nginx.wait()
        return False

    def start_nginx(self):
        d = os.path.join(self.rundir, "nginx")
        for sub in ("body", "proxy", "fastcgi", "uwsgi", "scgi"):
            os.makedirs(os.path.join(d, "tmp", sub), exist_ok=True)
        workers = self.spec.get("nginx_workers") or "auto"
        for attempt in range(5):  # a port picked free may be taken before nginx binds it
            listen = {}
            for key in ("http", "tcp"):
                host, port = parse_endpoint(self.spec[key], f"--{key}")
                listen[key] = f"{host}:{port or free_port(host)}"
            self.endpoints = listen
            write_atomic(os.path.join(d, "nginx.conf"),
                         nginx_conf(self.rundir, listen["http"], listen["tcp"], self.replicas,
                                    workers))
            if self.launch_nginx():
                log(f"nginx: pid {self.nginx.pid}, http {listen['http']}, tcp {listen['tcp']}")
                return
            fixed = all(parse_endpoint(self.spec[k], k)[1] for k in ("http", "tcp"))
            if fixed:
                break
        raise ClusterError(f"nginx did not start: see {d}/error.log")

    def reap_orphans(self):
        """nginx's workers outlive a master that was killed and keep its ports;
        the supervisor is their subreaper, so they are its children now: they
        are stopped before nginx starts again."""
        known = {r["proc"].pid for r in self.replicas if r["proc"]}
        if self.nginx:
            known.add(self.nginx.pid)
        for entry in os.listdir("/proc"):
            if entry.isdigit() and int(entry) not in known and parent_of(int(entry)) == os.getpid():
                try:
                    os.kill(int(entry), signal.SIGKILL)
                    os.waitpid(int(entry), 0)
                except (ProcessLookupError, ChildProcessError):
                    pass

    # -- state

    def write_cluster_json(self):
        doc = {
            "http": self.endpoints["http"],
            "tcp": self.endpoints["tcp"],
            "nginx_pid": self.nginx.pid,
            "supervisor_pid": os.getpid(),
            "replicas": [{"pid": r["proc"].pid, "http": r["http"], "tcp": r["tcp"],
                          "restarts": r["restarts"]} for r in self.replicas],
        }
        write_atomic(os.path.join(self.rundir, "cluster.json"), json.dumps(doc, indent=2) + "\n")

    def watch(self):
        """Restarts whatever died, on the same ports (nginx's config names them),
        until SIGTERM; a replica that keeps dying at start waits longer each time."""
        while not self.stopping:
            changed = False
            for k, r in enumerate(self.replicas):
                if r["proc"].poll() is None or self.stopping:
                    continue
                code = r["proc"].returncode
                quick = time.monotonic() - r["started"] < 2.0
                r["restarts"] += 1
                log(f"replica {k} (pid {r['proc'].pid}) exited with {code}: restart "
                    f"{r['restarts']}")
                if quick:
                    time.sleep(min(5.0, 0.5 * r["restarts"]))
                try:
                    self.spawn_replica(r, r["http"], r["tcp"])
                    self.wait_replica(r)
                    log(f"replica {k}: pid {r['proc'].pid} on {r['http']}, {r['tcp']}")
                except ClusterError as e:
                    log(f"replica {k}: {e}")
                changed = True
            if self.nginx.poll() is not None and not self.stopping:
                log(f"nginx (pid {self.nginx.pid}) exited with {self.nginx.returncode}: restart")
                self.reap_orphans()
                if not self.launch_nginx():
                    log("nginx did not come back: see nginx/error.log; trying again")
                changed = True
            if changed and not self.stopping:
                self.write_cluster_json()
            time.sleep(0.05)

    def stop_all(self):
        procs = []
        if self.nginx and self.nginx.poll() is None:
            self.nginx.send_signal(signal.SIGQUIT)  # graceful: open requests finish
            procs.append(self.nginx)
        for r in self.replicas:
            if r["proc"] and r["proc"].poll() is None:
                r["proc"].terminate()  # flatmpc serve: in-flight requests finish
                procs.append(r["proc"])
        deadline = time.monotonic() + 10.0
        for p in procs:
            try:
                p.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        self.reap_orphans()
        for r in self.replicas:
            pidfile = os.path.join(r["dir"], "pid")
            if os.path.exists(pidfile):
                os.unlink(pidfile)

    def run(self):
        def on_term(signum, frame):
            self.stopping = True

        signal.signal(signal.SIGTERM, on_term)
        signal.signal(signal.SIGINT, on_term)
        signal.signal(signal.SIGHUP, signal.SIG_IGN)
        # PR_SET_CHILD_SUBREAPER (36): orphans of nginx's master come to us.
        ctypes.CDLL(None, use_errno=True).prctl(36, 1, 0, 0, 0)
        try:
            self.start_replicas()
            self.start_nginx()
            self.write_cluster_json()
            log("ready")
            self.watch()
            log("stopping")
            return 0
        except ClusterError as e:
            write_atomic(os.path.join(self.rundir, "failed"), f"{e}\n")
            log(f"failed: {e}")
            return 1
        finally:
            self.stop_all()
            for name in ("cluster.json", "supervisor.pid"):
                path = os.path.join(self.rundir, name)
                if os.path.exists(path):
                    os.unlink(path)
            log("stopped")


# ---------------------------------------------------------------- commands


def cmd_start(a):
    if a.replicas < 1:
        raise ClusterError("--replicas must be at least 1")
    parse_endpoint(a.http, "--http")
    parse_endpoint(a.tcp, "--tcp")
    rundir = os.path.abspath(a.dir)
    flatmpc = find_flatmpc(a.flatmpc)
    nginx = find_nginx()
    if not os.path.isfile(a.store):
        raise ClusterError(f"--store {a.store}: no such file")
    checksum = store_checksum(flatmpc, a.store)
    os.makedirs(rundir, exist_ok=True)
    sup = read_pid(os.path.join(rundir, "supervisor.pid"))
    if ours(sup, rundir):
        raise ClusterError(f"a cluster is already running in {rundir} (supervisor pid {sup}): "
                           "stop it first")
    for stale in ("cluster.json", "failed"):
        if os.path.exists(os.path.join(rundir, stale)):
            os.unlink(os.path.join(rundir, stale))
    spec = {"replicas": a.replicas, "store": os.path.abspath(a.store), "http": a.http,
            "tcp": a.tcp, "flatmpc": flatmpc, "nginx": nginx, "threads": a.threads,
            "locator": a.locator, "nginx_workers": a.nginx_workers}
    write_atomic(os.path.join(rundir, "spec.json"), json.dumps(spec, indent=2) + "\n")
    with open(os.path.join(rundir, "supervisor.log"), "a") as logf:
        proc = subprocess.Popen([sys.executable, os.path.abspath(__file__), "supervise", "--dir",
                                 rundir], stdin=subprocess.DEVNULL, stdout=logf, stderr=logf,
                                start_new_session=True)
    write_atomic(os.path.join(rundir, "supervisor.pid"), f"{proc.pid}\n")
    deadline = time.monotonic() + a.wait
    while time.monotonic() < deadline:
        if os.path.exists(os.path.join(rundir, "cluster.json")):
            doc = load_cluster(rundir)
            log(f"{a.replicas} replica(s) of {a.store} (checksum {checksum}) behind nginx: "
                f"http://{doc['http']} tcp://{doc['tcp']}; {rundir}/cluster.json")
            print(json.dumps(doc))
            return 0
        if proc.poll() is not None:
            try:
                with open(os.path.join(rundir, "failed")) as f:
                    why = f.read().strip()
            except OSError:
                why = f"the supervisor exited with {proc.returncode}"
            raise ClusterError(f"start failed: {why} (log: {rundir}/supervisor.log)")
        time.sleep(0.05)
    proc.terminate()
    proc.wait(20)
    raise ClusterError(f"not ready within {a.wait:.0f} s (log: {rundir}/supervisor.log)")


def replica_dirs(rundir, doc):
    return [os.path.join(rundir, f"replica-{k}") for k in range(len(doc["replicas"]))]


def serving_checksum(endpoint):
    body = http_get(endpoint, "/v1/store", 2.0)
    try:
        return json.loads(body)["checksum"] if body else None
    except (ValueError, KeyError):
        return None


def cmd_reload(a):
    rundir = os.path.abspath(a.dir)
    doc = load_cluster(rundir)
    with open(os.path.join(rundir, "spec.json")) as f:
        spec = json.load(f)
    store = os.path.abspath(a.store)
    if not os.path.isfile(store):
        raise ClusterError(f"--store {a.store}: no such file")
    checksum = store_checksum(spec["flatmpc"], store)  # refused here: no replica touched
    for k, d in enumerate(replica_dirs(rundir, doc)):
        link = os.path.join(d, "store.fmpc")
        before = os.readlink(link)
        endpoint = doc["replicas"][k]["http"]
        point_link(link, store)
        pid = read_pid(os.path.join(d, "pid"))
        if not ours(pid, rundir):
            raise ClusterError(f"replica {k} is not running (the supervisor restarts it with "
                               "the new store)")
        if not send(pid, signal.SIGHUP):
            raise ClusterError(f"replica {k} exited during the reload (the supervisor restarts "
                               "it with the new store)")
        deadline = time.monotonic() + a.wait
        while serving_checksum(endpoint) != checksum:
            if time.monotonic() > deadline:
                point_link(link, before)
                raise ClusterError(
                    f"replica {k} did not serve checksum {checksum} within {a.wait:.0f} s "
                    f"(see {d}/serve.log); it keeps {before}; replicas 0..{k - 1} serve the "
                    "new store")
            time.sleep(0.05)
        log(f"replica {k} ({endpoint}) serves {checksum}")
    spec["store"] = store
    write_atomic(os.path.join(rundir, "spec.json"), json.dumps(spec, indent=2) + "\n")
    log(f"reloaded {len(doc['replicas'])} replica(s) with {a.store} (checksum {checksum})")
    return 0


def cmd_status(a):
    rundir = os.path.abspath(a.dir)
    doc = load_cluster(rundir)
    doc["nginx_alive"] = ours(doc["nginx_pid"], rundir)
    for r in doc["replicas"]:
        r["alive"] = ours(r["pid"], rundir)
        r["checksum"] = serving_checksum(r["http"])
    print(json.dumps(doc, indent=2))
    return 0 if doc["nginx_alive"] and all(r["alive"] for r in doc["replicas"]) else 1


def cmd_stop(a):
    rundir = os.path.abspath(a.dir)
    sup = read_pid(os.path.join(rundir, "supervisor.pid"))
    if ours(sup, rundir):
        send(sup, signal.SIGTERM)
        deadline = time.monotonic() + a.wait
        while alive(sup) and time.monotonic() < deadline:
            time.sleep(0.05)
        if alive(sup):
            send(sup, signal.SIGKILL)
    # Whatever a dead supervisor left behind: by pid file, then by binary and
    # command line (an nginx killed before it wrote its pid file).
    left = []
    pidfiles = []
    if os.path.isdir(rundir):
        pidfiles = [os.path.join(rundir, "nginx", "nginx.pid")] + [
            os.path.join(rundir, d, "pid") for d in sorted(os.listdir(rundir))
            if d.startswith("replica-")]
    for path in pidfiles:
        pid = read_pid(path)
        if ours(pid, rundir):
            left.append(pid)
        if os.path.exists(path):
            os.unlink(path)
    spec = {}
    try:
        with open(os.path.join(rundir, "spec.json")) as f:
            spec = json.load(f)
    except (OSError, ValueError):
        pass
    binaries = {os.path.realpath(b) for b in (spec.get("flatmpc"), spec.get("nginx")) if b}
    left += [pid for pid in processes_naming(rundir, binaries) if pid not in left]
    for pid in left:  # SIGTERM first: nginx's master takes its workers with it
        send(pid, signal.SIGTERM)
    deadline = time.monotonic() + 5.0
    while any(alive(p) for p in left) and time.monotonic() < deadline:
        time.sleep(0.05)
    for pid in left:
        if alive(pid):
            send(pid, signal.SIGKILL)
    for name in ("cluster.json", "supervisor.pid"):
        path = os.path.join(rundir, name)
        if os.path.exists(path):
            os.unlink(path)
    if sup is None and not left:
        log(f"no cluster running in {rundir}")
    else:
        log(f"stopped the cluster in {rundir}" +
            (f" (killed {len(left)} process(es) a dead supervisor left)" if left else ""))
    return 0


def main(argv):
    p = argparse.ArgumentParser(
        prog="cluster.sh",
        description="Replicas of flatmpc serve behind nginx: start, reload, status, stop.")
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("start", help="start N replicas and nginx in the background")
    s.add_argument("--replicas", type=int, default=3, help="flatmpc serve processes (default 3)")
    s.add_argument("--store", required=True, help="the store every replica serves")
    s.add_argument("--http", default="127.0.0.1:8080", help="nginx's HTTP address (port 0: free)")
    s.add_argument("--tcp", default="127.0.0.1:9090", help="nginx's TCP address (port 0: free)")
    s.add_argument("--dir", required=True, help="run directory: config, pid files, logs")
    s.add_argument("--flatmpc", help="the flatmpc binary (default: build/app/flatmpc, $FLATMPC)")
    s.add_argument("--threads", type=int, default=0, help="flatmpc serve --threads per replica")
    s.add_argument("--locator", help="flatmpc serve --locator")
    s.add_argument("--nginx-workers", default="auto", help="nginx worker_processes (auto)")
    s.add_argument("--wait", type=float, default=60.0, help="seconds to wait for readiness")
    r = sub.add_parser("reload", help="roll a new store through the replicas, one at a time")
    r.add_argument("--dir", required=True)
    r.add_argument("--store", required=True, help="the new store")
    r.add_argument("--wait", type=float, default=60.0, help="seconds per replica")
    st = sub.add_parser("status", help="cluster.json with liveness and served checksums")
    st.add_argument("--dir", required=True)
    t = sub.add_parser("stop", help="stop nginx and the replicas this cluster started")
    t.add_argument("--dir", required=True)
    t.add_argument("--wait", type=float, default=30.0, help="seconds to wait for a clean stop")
    sv = sub.add_parser("supervise", help=argparse.SUPPRESS)
    sv.add_argument("--dir", required=True)
    a = p.parse_args(argv)
    try:
        if a.command == "supervise":
            return Supervisor(os.path.abspath(a.dir)).run()
        return {"start": cmd_start, "reload": cmd_reload, "status": cmd_status,
                "stop": cmd_stop}[a.command](a)
    except ClusterError as e:
        print(f"cluster.sh {a.command}: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

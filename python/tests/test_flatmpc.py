"""The Python package against the CLI: the same answers (the CLI is the
oracle, the same C++ underneath), the batch against one call per row, the
errors a notebook user meets, a server through Client, and simulate()
against `flatmpc sim`'s CSV. Runs as the ctest case python.pytest
(PYTHONPATH=build/python); the store is the paper's problem with Np = 2,
built by flatmpc.build() itself."""
import csv
import json
import math
import os
import re
import subprocess
import time

import numpy as np
import pytest

import flatmpc

BINARY = os.environ.get("FLATMPC_BINARY", "build/app/flatmpc")
SOURCE = os.environ.get("FLATMPC_SOURCE_DIR", ".")


@pytest.fixture(scope="session")
def scratch(tmp_path_factory):
    return tmp_path_factory.mktemp("flatmpc")


@pytest.fixture(scope="session")
def store(scratch):
    with open(os.path.join(SOURCE, "data", "paper.json")) as f:
        cfg = json.load(f)
    cfg["mpc"]["Np"] = 2
    config = scratch / "np2.json"
    config.write_text(json.dumps(cfg))
    out = scratch / "np2.fmpc"
    summary = flatmpc.build(str(config), str(out), threads=2)
    assert summary["regions"] > 1000
    assert summary["bytes"] == os.path.getsize(out)
    assert summary["certified"]
    assert summary["seconds"] > 0
    assert re.fullmatch(r"[0-9a-f]{16}", summary["checksum"])
    return str(out), str(config)


@pytest.fixture(scope="session")
def controller(store):
    return flatmpc.Controller(store[0])


def cli(*args):
    r = subprocess.run([BINARY, *args], capture_output=True, text=True, timeout=120)
    return r.returncode, r.stdout, r.stderr


def states(n, seed=3, scale=1.0):
    rng = np.random.default_rng(seed)
    lo = np.array([-1.5, -1.5, -1.5, -1, -1, -1])
    return scale * rng.uniform(lo, -lo, size=(n, 6))


def test_controller_describes_itself(controller):
    assert controller.regions > 1000
    assert controller.locator == "grid"
    assert "grid" in flatmpc.locator_names()
    assert flatmpc.OutsideFeasibleSet.__mro__[1] is ValueError


def test_evaluate_is_the_cli_answer(controller, store):
    checked = 0
    for x in states(40):
        psi = float(x[0]) * 0.3
        code, out, _ = cli("eval", "--store", store[0], "--x", ",".join(repr(float(v)) for v in x),
                           "--psi", repr(psi))
        if code != 0:
            with pytest.raises(flatmpc.OutsideFeasibleSet):
                controller.evaluate(x, psi=psi)
            continue
        want = json.loads(out)
        got = controller.evaluate(x, psi=psi)
        assert got.region == want["region"]
        assert list(got.v) == want["v"]
        assert got.thrust == want["u"]["thrust"]
        assert got.roll == want["u"]["roll"]
        assert got.pitch == want["u"]["pitch"]
        assert got.cost == want["cost"]
        assert list(got.sequence) == [v for step in want["sequence"] for v in step]
        assert got.fallback is False
        checked += 1
    assert checked > 10


def test_outside_strict_raises_and_nearest_falls_back(controller):
    far = [1.5, 1.5, 1.5, 1, 1, 1]
    with pytest.raises(flatmpc.OutsideFeasibleSet):
        controller.evaluate(far)
    with pytest.raises(ValueError):  # the same exception, as a ValueError
        controller.evaluate(far, mode="strict")
    c = controller.evaluate(far, mode="nearest")
    assert c.fallback is True
    assert 0 <= c.thrust <= 14.2245 + 1e-9


def test_bad_input_raises_value_error(controller, store):
    for x in ([0, 0, math.nan, 0, 0, 0], [0, 0, 0, math.inf, 0, 0]):
        with pytest.raises(ValueError, match="finite"):
            controller.evaluate(x)
    with pytest.raises(ValueError, match="finite"):
        controller.evaluate([0] * 6, psi=math.nan)
    with pytest.raises(ValueError, match="6 numbers"):
        controller.evaluate([0, 0, 0])
    with pytest.raises(ValueError, match="mode"):
        controller.evaluate([0] * 6, mode="fuzzy")
    with pytest.raises(ValueError, match="/nonexistent/x.fmpc"):
        flatmpc.Controller("/nonexistent/x.fmpc")
    with pytest.raises(ValueError, match="kdtree9"):
        flatmpc.Controller(store[0], locator="kdtree9")


def test_batch_equals_one_call_per_row(controller):
    X = np.vstack([states(500), states(100, seed=9, scale=1.0) * 1.0,
                   [[0, 0, math.nan, 0, 0, 0]], [[1.5, 1.5, 1.5, 1, 1, 1]]])
    psi = np.linspace(-1, 1, len(X))
    b = controller.evaluate_batch(X, psi=psi)
    assert b["status"].dtype == np.int8 and b["region"].dtype == np.int32
    assert b["v"].shape == (len(X), 3)
    assert b["status"][-2] == 2 and b["status"][-1] == 1
    assert (b["status"] == 0).sum() > 300
    for i, x in enumerate(X):
        if b["status"][i] != 0:
            assert b["region"][i] == -1
            assert np.isnan(b["cost"][i]) and np.isnan(b["v"][i]).all()
            if b["status"][i] == 1:
                with pytest.raises(flatmpc.OutsideFeasibleSet):
                    controller.evaluate(x, psi=psi[i])
            continue
        c = controller.evaluate(x, psi=psi[i])
        # The batch starts each walk at the previous row's region: on a shared
        # facet another region may answer, with the same law there.
        if c.region == b["region"][i]:
            assert list(c.v) == list(b["v"][i])
            assert (c.thrust, c.roll, c.pitch, c.cost) == (
                b["thrust"][i], b["roll"][i], b["pitch"][i], b["cost"][i])
        else:
            assert np.abs(c.v - b["v"][i]).max() < 1e-9
    one = controller.evaluate_batch(X[:10], psi=0.25)
    for i in range(10):
        if one["status"][i] == 0:
            assert one["thrust"][i] == controller.evaluate(X[i], psi=0.25).thrust
    ints = controller.evaluate_batch(np.zeros((3, 6), dtype=np.int64))
    assert (ints["status"] == 0).all()


def test_batch_refuses_bad_shapes_and_dtypes(controller):
    with pytest.raises(ValueError, match=r"\(5,\)"):
        controller.evaluate_batch(np.zeros(5))
    with pytest.raises(ValueError, match=r"\(3, 5\)"):
        controller.evaluate_batch(np.zeros((3, 5)))
    with pytest.raises(ValueError, match=r"\(2, 3, 6\)"):
        controller.evaluate_batch(np.zeros((2, 3, 6)))
    with pytest.raises(ValueError, match="dtype"):
        controller.evaluate_batch(np.array([["a"] * 6]))
    with pytest.raises(ValueError, match=r"psi"):
        controller.evaluate_batch(np.zeros((4, 6)), psi=np.zeros(3))
    empty = controller.evaluate_batch(np.zeros((0, 6)))
    assert empty["status"].shape == (0,)


def test_build_refuses_a_bad_configuration(scratch):
    bad = scratch / "bad.json"
    bad.write_text("{\"model\": 1}")
    with pytest.raises(ValueError):
        flatmpc.build(str(bad), str(scratch / "never.fmpc"))
    assert not os.path.exists(scratch / "never.fmpc")
    with pytest.raises(ValueError, match="threads"):
        flatmpc.build(str(bad), str(scratch / "never.fmpc"), threads=-1)


@pytest.fixture(scope="module")
def server(store):
    proc = subprocess.Popen([BINARY, "serve", "--store", store[0], "--http", "127.0.0.1:0",
                             "--tcp", "127.0.0.1:0"], stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL, text=True)
    try:
        deadline = time.time() + 30
        line = ""
        while time.time() < deadline and "tcp://" not in line:
            line = proc.stdout.readline()
            if not line and proc.poll() is not None:
                break
        http = re.search(r"http://[0-9.]+:[0-9]+", line)
        tcp = re.search(r"tcp://[0-9.]+:[0-9]+", line)
        assert http and tcp, "the server did not start: %r" % line
        yield http.group(0), tcp.group(0)
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def test_client_answers_as_the_controller(server, controller):
    http, tcp = server
    for url in (http, tcp):
        client = flatmpc.Client(url, timeout=2.0)
        assert client.url == url
        for x in states(20, seed=5, scale=0.5):
            want = controller.evaluate(x, psi=0.2)
            got = client.evaluate(x, psi=0.2)
            assert got.region == want.region
            assert np.abs(got.v - want.v).max() <= 1e-12
            assert abs(got.thrust - want.thrust) <= 1e-12
        with pytest.raises(flatmpc.OutsideFeasibleSet):
            client.evaluate([1.5, 1.5, 1.5, 1, 1, 1])
    assert flatmpc.Client(http).evaluate([1.5, 1.5, 1.5, 1, 1, 1], mode="nearest").fallback


def test_client_errors(server):
    with pytest.raises(ValueError):
        flatmpc.Client("ftp://127.0.0.1:1")
    with pytest.raises(ValueError, match="timeout"):
        flatmpc.Client(server[0], timeout=0)
    dead = flatmpc.Client("tcp://127.0.0.1:1", timeout=0.5)
    with pytest.raises(flatmpc.ServerError) as e:
        dead.evaluate([0] * 6)
    assert isinstance(e.value, ConnectionError)
    with pytest.raises(ValueError, match="finite"):
        flatmpc.Client(server[1]).evaluate([math.nan] * 6)


def read_csv(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def test_simulate_is_the_cli_flight(store, scratch):
    walk = flatmpc.Controller(store[0], locator="walk")
    path = scratch / "flight.csv"
    code, _, err = cli("sim", "--store", store[0], "--x0", "1.2,-1.0,0.8,0,0,0", "--steps", "200",
                       "--yaw-rate", "0.2", "--out", str(path))
    assert code == 0, err
    want = read_csv(path)
    got = flatmpc.simulate(walk, [1.2, -1.0, 0.8, 0, 0, 0], steps=200, yaw_rate=0.2)
    assert set(want) == set(got)
    for column in want:
        if column == "lookup_ns":
            continue
        assert np.array_equal(got[column], want[column]), column


def test_simulate_flies_a_mission(store, scratch, controller):
    square = [{"p": [0.5, 0, 0], "hold_s": 0.5}, {"p": [0.5, 0.5, 0], "hold_s": 0.5},
              {"p": [0, 0.5, 0], "hold_s": 0.5}, {"p": [0, 0, 0], "hold_s": 0.5}]
    mission = scratch / "square.json"
    mission.write_text(json.dumps({"waypoints": square}))
    run = flatmpc.simulate(controller, [0] * 6, steps=1500, waypoints=square)
    assert run["reached_step"].tolist() == sorted(run["reached_step"].tolist())
    assert (run["reached_step"] >= 0).all()
    assert {"ref_x", "ref_y", "ref_z"} <= set(run)
    from_file = flatmpc.simulate(controller, [0] * 6, steps=1500, waypoints=str(mission))
    assert from_file["reached_step"].tolist() == run["reached_step"].tolist()
    code, out, err = cli("sim", "--store", store[0], "--locator", "grid", "--x0", "0,0,0,0,0,0",
                         "--steps", "1500", "--waypoints", str(mission), "--json")
    assert code == 0, err
    assert json.loads(out)["waypoints_reached_step"] == run["reached_step"].tolist()
    with pytest.raises(ValueError, match="waypoint 0"):
        flatmpc.simulate(controller, [0] * 6, waypoints=[{"p": [1, 2]}])
    with pytest.raises(ValueError, match="no waypoints"):
        flatmpc.simulate(controller, [0] * 6, waypoints=[])
    with pytest.raises(ValueError, match="steps"):
        flatmpc.simulate(controller, [0] * 6, steps=0)
    with pytest.raises(TypeError):
        flatmpc.simulate("not a source", [0] * 6)


def test_simulate_through_a_server(server, store, controller):
    tcp = flatmpc.Client(server[1])
    with pytest.raises(ValueError, match="config"):
        flatmpc.simulate(tcp, [1.2, -1.0, 0.8, 0, 0, 0], steps=10)
    remote = flatmpc.simulate(tcp, [1.2, -1.0, 0.8, 0, 0, 0], steps=100, config=store[1],
                              mode="strict")
    local = flatmpc.simulate(flatmpc.Controller(store[0], locator="walk"),
                             [1.2, -1.0, 0.8, 0, 0, 0], steps=100, mode="strict")
    assert np.abs(remote["x"] - local["x"]).max() < 1e-9


# Problem kinds of SPEC section 13: flatmpc.Mpqp and flatmpc.Lti from numpy,
# held against the CLI's build of the same problem in data/ (the peers' own
# test problems) and `flatmpc eval --theta`.

def factory_problem():
    return flatmpc.Mpqp(
        H=2 * np.diag([153.0, 162.0, 162.0, 126.0]), f=25 * np.ones(4), F=np.zeros((4, 2)),
        A=np.vstack([[1, 1, 0, 0], [0, 0, 1, 1], [-1, 0, -1, 0], [0, -1, 0, -1], -np.eye(4)]),
        b=[350, 600, 0, 0, 0, 0, 0, 0],
        B=np.vstack([[0, 0], [0, 0], [-1, 0], [0, -1], np.zeros((4, 2))]),
        thmin=[0, 0], thmax=[1000, 1000], name="ppopt_factory")


def test_mpqp_builds_the_peers_region_count_and_answers_as_the_cli(scratch):
    problem = factory_problem()
    assert problem.kind == "mpqp"
    out = scratch / "factory.fmpc"
    summary = problem.build(str(out), threads=2)
    assert summary["regions"] == 4 and summary["certified"]
    c = flatmpc.Controller(str(out))
    assert c.kind == "mpqp" and c.regions == 4 and c.locator == "rtree"
    # The same problem from its config, built by the binary, answers alike.
    cli_store = scratch / "factory_cli.fmpc"
    subprocess.run([BINARY, "build", "--config", os.path.join(SOURCE, "data", "ppopt_factory.json"),
                    "--out", str(cli_store)], check=True, capture_output=True)
    Theta = np.array([[300.0, 500.0], [100.0, 200.0], [10.0, 900.0], [950.0, 0.0]])
    batch = c.solve_batch(Theta)
    for i, theta in enumerate(Theta):
        one = c.solve(theta)
        cli = json.loads(subprocess.run(
            [BINARY, "eval", "--store", str(cli_store), "--theta", ",".join(map(repr, theta))],
            check=True, capture_output=True, text=True).stdout)
        assert one.region == cli["region"] == batch["region"][i]
        assert np.array_equal(one.z, np.array(cli["z"]))
        assert np.array_equal(batch["z"][i], one.z)
        assert one.cost == cli["cost"] == batch["cost"][i]


def test_solve_outside_raises_and_batches_mark_it(scratch):
    out = scratch / "factory2.fmpc"
    factory_problem().build(str(out))
    c = flatmpc.Controller(str(out))
    with pytest.raises(flatmpc.OutsideFeasibleSet):
        c.solve([900, 900])  # z1 + z2 <= 350 and z3 + z4 <= 600: at most 950 in all
    with pytest.raises(ValueError, match="theta must be 2 numbers"):
        c.solve([1.0])
    with pytest.raises(ValueError, match="use solve"):
        c.evaluate([0] * 6)
    b = c.solve_batch(np.array([[900.0, 900.0], [np.nan, 1.0]]))
    assert list(b["status"]) == [1, 2]
    assert np.isnan(b["z"]).all() and list(b["region"]) == [-1, -1]


def test_lti_builds_mpt3s_five_regions(scratch):
    problem = flatmpc.Lti(A=[[1.4]], B=[[1.0]], Q=[[1.0]], R=[[1.0]], N=2, xmin=[-5], xmax=[5],
                          umin=[-1], umax=[1])
    out = scratch / "mpt3.fmpc"
    assert problem.build(str(out))["regions"] == 5
    c = flatmpc.Controller(str(out))
    s = c.solve([2.0])
    assert s.z.shape == (1,) and s.z[0] == pytest.approx(-1.0)
    with pytest.raises(flatmpc.OutsideFeasibleSet):
        c.solve([3.8])  # the feasible set is +-3.7755


def test_problems_refuse_bad_data_naming_the_field():
    with pytest.raises(ValueError, match="mpqp.H: must be positive definite"):
        flatmpc.Mpqp(H=[[1, 0], [0, -1]], f=[0, 0], F=np.zeros((2, 1)), A=[[1, 0]], b=[1], B=[[0]],
                     thmin=[-1], thmax=[1])
    with pytest.raises(ValueError, match="mpqp.b: must have 1 entries"):
        flatmpc.Mpqp(H=np.eye(2), f=[0, 0], F=np.zeros((2, 1)), A=[[1, 0]], b=[1, 2], B=[[0]],
                     thmin=[-1], thmax=[1])
    with pytest.raises(ValueError, match="lti.R: must be positive definite"):
        flatmpc.Lti(A=[[1.0]], B=[[1.0]], Q=[[1.0]], R=[[0.0]], N=2, xmin=[-1], xmax=[1],
                    umin=[-1], umax=[1])

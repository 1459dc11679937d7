#!/usr/bin/python3
"""The paper's FIG. 1, FIG. 2 and TAB. 1, from our own runs.

    scripts/figures.py --store data/paper.fmpc --out out/ [--bench bench.json]

Runs `flatmpc info` and `flatmpc sim` (one closed-loop flight per locator and
the online QP, all from the paper's start, plus a flight from a harder start),
reads a `flatmpc bench --json` result (or runs one), and writes into --out:

    fig1_sets.png               U, V*, V_psi and S_v (3-D and two slices)
    fig2_time_and_regions.png   time per step for each method; the states
                                coloured by critical region
    tab1.md, tab1.png           TAB. 1 with our columns beside the paper's
    mission.png, mission.csv    a waypoint mission (--mission, default the
                                1 m square of data/square_mission.json) in
                                3-D, the path coloured by critical region
    sim_<method>.csv            the flights the figures are drawn from

Needs python3-matplotlib and python3-numpy (Debian packages; setup.sh
installs them).
"""
import argparse
import csv
import json
import math
import os
import subprocess
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402

PAPER = {"regions": 19612, "mean_ms": 34.79, "bytes": 45e6}
PAPER_X0 = "1.2,-1.0,0.8,0,0,0"
# A start that meets the constraints: at the edge of the box, moving fast.
HARD_X0 = "1.27,-1.31,1.14,0.92,0.79,-0.24"
METHODS = ["linear", "first_hit", "rtree", "grid", "walk", "online_qp"]
COLOURS = {"linear": "k", "first_hit": "tab:red", "rtree": "tab:orange", "grid": "tab:blue",
           "walk": "tab:green", "online_qp": "tab:purple", "tree": "tab:brown"}


def run(cmd):
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit("figures.py: %s failed (%d): %s" % (" ".join(cmd), r.returncode,
                                                     r.stderr.strip()))
    return r.stdout


def read_csv(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


# ---------------------------------------------------------------- the sets
def attitude(v, psi, g):
    """phi_psi(v) (paper eq. 4) for an array of v (..., 3)."""
    w3 = v[..., 2] + g
    T = np.sqrt(v[..., 0] ** 2 + v[..., 1] ** 2 + w3 ** 2)
    s, c = math.sin(psi), math.cos(psi)
    with np.errstate(divide="ignore", invalid="ignore"):
        roll = np.arcsin(np.clip((v[..., 0] * s - v[..., 1] * c) / T, -1, 1))
        pitch = np.arctan((v[..., 0] * c + v[..., 1] * s) / w3)
    return T, roll, pitch, w3


def in_v_psi(v, psi, m):
    """V_psi = {v : phi_psi(v) in U}: the yaw-dependent set of eq. (5b)."""
    T, roll, pitch, w3 = attitude(v, psi, m["g"])
    e = m["eps_max"]
    return (w3 > 0) & (T <= m["Tmax"]) & (np.abs(roll) <= e) & (np.abs(pitch) <= e)


def in_v_star(v, m):
    """V* = the intersection of V_psi over all yaws (closed form)."""
    w3 = v[..., 2] + m["g"]
    r = np.hypot(v[..., 0], v[..., 1])
    return (r <= math.tan(m["eps_max"]) * w3) & (np.sqrt(r ** 2 + w3 ** 2) <= m["Tmax"])


def in_sv(v, sv):
    H, h = np.array(sv["H"]), np.array(sv["h"])
    return np.all(v @ H.T <= h + 1e-12, axis=-1)


def sv_faces(sv):
    H, h, V = np.array(sv["H"]), np.array(sv["h"]), np.array(sv["vertices"])
    faces = []
    for row, rhs in zip(H, h):
        on = V[np.abs(V @ row - rhs) < 1e-9]
        if len(on) < 3:
            continue
        centre = on.mean(axis=0)
        u = on[0] - centre
        u /= np.linalg.norm(u)
        w = np.cross(row, u)
        angles = np.arctan2((on - centre) @ w, (on - centre) @ u)
        faces.append(on[np.argsort(angles)])
    return faces


def fig1(info, path):
    m = info["problem"]
    sv = info["S_v"]
    e, Tmax, g = m["eps_max"], m["Tmax"], m["g"]
    fig = plt.figure(figsize=(13, 10))

    # (a) U in the physical inputs.
    ax = fig.add_subplot(2, 2, 1, projection="3d")
    E = math.degrees(e)
    corners = np.array([[r, p, t] for r in (-E, E) for p in (-E, E) for t in (0, Tmax)])
    box = [[0, 1, 3, 2], [4, 5, 7, 6], [0, 1, 5, 4], [2, 3, 7, 6], [0, 2, 6, 4], [1, 3, 7, 5]]
    ax.add_collection3d(Poly3DCollection([corners[f] for f in box], alpha=0.25,
                                         facecolor="tab:gray", edgecolor="k"))
    ax.set_xlim(-1.3 * E, 1.3 * E)
    ax.set_ylim(-1.3 * E, 1.3 * E)
    ax.set_zlim(0, 1.1 * Tmax)
    ax.set_xlabel("roll phi (deg)")
    ax.set_ylabel("pitch theta (deg)")
    ax.set_zlabel("thrust T (m/s^2)")
    ax.set_title("(a) U: |phi|, |theta| <= %.1f deg, 0 <= T <= %.2f m/s^2" % (E, Tmax))

    # (b) V* and S_v in the flat inputs.
    ax = fig.add_subplot(2, 2, 2, projection="3d")
    faces = sv_faces(sv)
    ax.add_collection3d(Poly3DCollection(faces, alpha=0.45, facecolor="tab:blue",
                                         edgecolor="navy"))
    t = math.tan(e)
    phi = np.linspace(0, 2 * math.pi, 60)
    top = Tmax / math.sqrt(1 + t * t)  # w3 where the cone meets the sphere
    w3 = np.linspace(0, top, 12)
    P, W = np.meshgrid(phi, w3)
    ax.plot_wireframe(t * W * np.cos(P), t * W * np.sin(P), W - g, color="tab:orange",
                      linewidth=0.5, alpha=0.6)
    cap = np.linspace(0, math.atan(t), 6)
    P, C = np.meshgrid(phi, cap)
    ax.plot_wireframe(Tmax * np.sin(C) * np.cos(P), Tmax * np.sin(C) * np.sin(P),
                      Tmax * np.cos(C) - g, color="tab:orange", linewidth=0.5, alpha=0.6)
    V = np.array(sv["vertices"])
    ax.scatter(V[:, 0], V[:, 1], V[:, 2], color="navy", s=18)
    ax.set_xlabel("v1 (m/s^2)")
    ax.set_ylabel("v2 (m/s^2)")
    ax.set_zlabel("v3 (m/s^2)")
    ax.set_title("(b) V* (orange, every yaw) and S_v (blue, %d vertices)" % len(V))

    # (c), (d) slices: V_psi for two yaws, V*, S_v.
    for k, (name, d) in enumerate([("v2 = 0", np.array([1.0, 0.0, 0.0])),
                                   ("v1 = v2 (diagonal)",
                                    np.array([1.0, 1.0, 0.0]) / math.sqrt(2))]):
        ax = fig.add_subplot(2, 2, 3 + k)
        s = np.linspace(-4.0, 4.0, 500)
        z = np.linspace(-g - 0.5, Tmax - g + 0.5, 500)
        S, Z = np.meshgrid(s, z)
        v = S[..., None] * d + Z[..., None] * np.array([0.0, 0.0, 1.0])
        for psi, colour, label in [(0.0, "tab:red", "V_psi, psi = 0"),
                                   (math.pi / 4, "tab:green", "V_psi, psi = 45 deg")]:
            ax.contour(S, Z, in_v_psi(v, psi, m).astype(float), levels=[0.5], colors=colour,
                       linewidths=1.2)
            ax.plot([], [], color=colour, label=label)
        ax.contour(S, Z, in_v_star(v, m).astype(float), levels=[0.5], colors="tab:orange",
                   linewidths=2.0, linestyles="--")
        ax.plot([], [], color="tab:orange", linestyle="--", label="V* (all yaws)")
        ax.contourf(S, Z, in_sv(v, sv).astype(float), levels=[0.5, 1.5], colors=["tab:blue"],
                    alpha=0.45)
        ax.fill([], [], color="tab:blue", alpha=0.45, label="S_v")
        ax.set_xlabel("along (%.2f, %.2f, 0) (m/s^2)" % (d[0], d[1]))
        ax.set_ylabel("v3 (m/s^2)")
        ax.set_title("(%s) slice %s" % ("cd"[k], name))
        ax.text(0.02, 0.97, "here V_psi for psi = %s deg lies on V* (dashed)" % ("0", "45")[k],
                transform=ax.transAxes, fontsize=8, va="top")
        ax.legend(loc="lower left", fontsize=8)
    fig.suptitle("FIG. 1: the input set U, the flat-input sets V_psi and V*, and the inner "
                 "approximation S_v (our store's)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ---------------------------------------------------------------- FIG. 2
def colour_by_region(ax, t, ys, regions, names):
    """Positions over time, each sample coloured by its critical region;
    returns the regions in order of first visit."""
    ids = list(dict.fromkeys(int(r) for r in regions))
    cmap = plt.get_cmap("tab10")
    index = {r: i for i, r in enumerate(ids)}
    colours = [cmap(index[int(r)] % 10) for r in regions]
    for y, marker in zip(ys, ["o", "^", "s"]):
        ax.plot(t, y, color="0.75", linewidth=0.8, zorder=1)
        ax.scatter(t, y, c=colours, s=9, marker=marker, zorder=3, linewidths=0)
    handles = [plt.Line2D([], [], color="0.3", marker=m, linestyle="", label=n)
               for n, m in zip(names, ["o", "^", "s"])]
    for r in ids[:9]:
        steps = np.flatnonzero(regions == r)
        label = "region %d%s: %d steps (first %d)" % (
            r, " (unconstrained)" if r == 0 else "", len(steps), steps[0])
        handles.append(plt.Line2D([], [], color=cmap(index[r] % 10), marker="o",
                                  linestyle="", label=label))
    ax.legend(handles=handles, fontsize=8, loc="lower right", ncol=2)
    return ids


def fig2(runs, hard, path):
    fig, axes = plt.subplots(3, 1, figsize=(11, 11), sharex=False)
    ax = axes[0]
    for method, data in runs.items():
        us = np.maximum(data["lookup_ns"], 1.0) / 1e3
        note = " (region 0 is its first test)" if method == "first_hit" else ""
        ax.semilogy(data["t"], us, color=COLOURS.get(method, "k"), linewidth=0.9,
                    label="%s: median %.2f us%s" % (method, float(np.median(us)), note))
    ax.axhline(PAPER["mean_ms"] * 1e3, color="k", linestyle="--", linewidth=1)
    ax.text(0.5, PAPER["mean_ms"] * 1e3 * 1.3, "paper: sequential search in MATLAB, mean %.2f ms"
            % PAPER["mean_ms"], fontsize=8)
    ax.set_ylabel("time per step (us)")
    ax.set_xlabel("t (s)")
    ax.set_ylim(0.02, 2e5)
    ax.set_title("Computation time per control step, x0 = (%s), embedded, one flight each"
                 % PAPER_X0)
    ax.legend(fontsize=8, ncol=3, loc="center right", bbox_to_anchor=(1.0, 0.45))
    ax.grid(True, which="both", alpha=0.3)

    for ax, (label, data) in zip(axes[1:], [("x0 = (%s)" % PAPER_X0, runs["walk"]),
                                            ("x0 = (%s)" % HARD_X0, hard)]):
        ids = colour_by_region(ax, data["t"], [data["x"], data["y"], data["z"]],
                               data["region"], ["x", "y", "z"])
        ax.set_ylabel("position (m)")
        if len(ids) > 1:  # the constrained steps are the first few: zoom in
            ins = ax.inset_axes([0.45, 0.5, 0.22, 0.42])
            first = data["t"] <= 1.0
            colour_by_region(ins, data["t"][first],
                             [data[k][first] for k in ("x", "y", "z")],
                             data["region"][first], ["x", "y", "z"])
            ins.get_legend().remove()
            ins.set_title("first 1 s", fontsize=8)
            ins.tick_params(labelsize=7)
        ax.set_title("Positions x, y, z coloured by critical region, %s: %d region%s visited "
                     "(walk locator)" % (label, len(ids), "" if len(ids) == 1 else "s"))
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("t (s)")
    fig.suptitle("FIG. 2: computation time (top) and the state coloured by critical region")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ---------------------------------------------------------------- TAB. 1
def mission_figure(flight, waypoints, summary, path):
    """The mission's path in 3-D, coloured by critical region, the waypoints
    marked and numbered in the order flown."""
    fig = plt.figure(figsize=(9, 7.5))
    ax = fig.add_subplot(111, projection="3d")
    regions = flight["region"].astype(int)
    ids = list(dict.fromkeys(regions))
    cmap = plt.get_cmap("tab10")
    index = {r: i for i, r in enumerate(ids)}
    ax.plot(flight["x"], flight["y"], flight["z"], color="0.75", linewidth=0.8)
    ax.scatter(flight["x"], flight["y"], flight["z"], s=6, linewidths=0,
               c=[cmap(index[r] % 10) for r in regions])
    for i, (w, step) in enumerate(zip(waypoints, summary["waypoints_reached_step"])):
        ax.scatter([w["p"][0]], [w["p"][1]], [w["p"][2]], marker="*", s=220, color="k",
                   zorder=5)
        label = "%d: step %s" % (i, step if step is not None else "never")
        ax.text(w["p"][0], w["p"][1], w["p"][2] + 0.06, label, fontsize=9)
    handles = [plt.Line2D([], [], color=cmap(index[r] % 10), marker="o", linestyle="",
                          label="region %d: %d steps" % (r, int(np.sum(regions == r))))
               for r in ids[:9]]
    handles.append(plt.Line2D([], [], color="k", marker="*", linestyle="", markersize=12,
                              label="waypoint (number: reached at step)"))
    ax.legend(handles=handles, fontsize=8, loc="upper left")
    # Equal spans on the three axes (a flat mission stays flat on screen).
    pts = np.array([flight["x"], flight["y"], flight["z"]])
    centre = 0.5 * (pts.min(axis=1) + pts.max(axis=1))
    half = max(0.5, 0.5 * float(np.max(pts.max(axis=1) - pts.min(axis=1))))
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_title("Waypoint mission: %d waypoints, all reached: %s; inputs in U: %s"
                 % (len(waypoints), all(s is not None for s in summary["waypoints_reached_step"]),
                    summary["inputs_in_U"]))
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def table(info, bench):
    cold, traj, sp = bench["cold"], bench["trajectory"], bench["speedup"]["cold"]
    best = min((m for m in cold if m not in ("linear", "first_hit", "online_qp")),
               key=lambda m: cold[m]["median_ns"])
    us = lambda ns: "%.3f us" % (ns / 1e3)  # noqa: E731
    rows = [
        ("Number of regions (M)", "%d" % PAPER["regions"], "%d" % info["regions"]),
        ("Average computation time, sequential search (linear: every region)",
         "%.2f ms" % PAPER["mean_ms"], us(cold["linear"]["mean_ns"])),
        ("Average computation time, first_hit (stops at the first region holding x)", "-",
         us(cold["first_hit"]["mean_ns"])),
        ("Average computation time, %s (the fastest locator here)" % best, "-", us(cold[best]["mean_ns"])),
        ("Median / p99 / max, %s" % best, "-", "%s / %s / %s" % (
            us(cold[best]["median_ns"]), us(cold[best]["p99_ns"]), us(cold[best]["max_ns"]))),
        ("Median / p99, online QP (own solver)", "-", "%s / %s" % (
            us(cold["online_qp"]["median_ns"]), us(cold["online_qp"]["p99_ns"]))),
        ("Median, walk along trajectories", "-", us(traj["walk"]["median_ns"])),
        ("%s vs linear, the sequential search (median / p99)" % best, "-", "%.0fx / %.0fx" % (
            sp["%s_vs_linear" % best], sp["%s_vs_linear_p99" % best])),
        ("%s vs first_hit (mean / p99)" % best, "-", "%.0fx / %.0fx" % (
            sp["%s_vs_first_hit_mean" % best], sp["%s_vs_first_hit_p99" % best])),
        ("%s vs online QP (median / p99)" % best, "-", "%.1fx / %.1fx" % (
            sp["%s_vs_online_qp" % best], sp["%s_vs_online_qp_p99" % best])),
        ("Size of exported data", "45 MB", "%.3f MB" % (info["store_bytes"] / 1e6)),
    ]
    # States whose optimum has an active constraint (where explicit MPC earns
    # its keep), infeasible states (strict mode's miss path) and one interior
    # point of every region (the worst case, issue 26), when the bench
    # measured them; "interleaved" when the methods took turns.
    mode = ("interleaved every %d queries" % bench["interleave"]) if bench.get("interleave") \
        else "one pass per method"
    for kind, label in (("constrained", "constrained states"), ("miss", "infeasible states"),
                        ("per_region", "one interior point of every region")):
        if kind not in bench:
            continue
        w = bench[kind]
        kbest = min((m for m in w if m not in ("linear", "first_hit", "online_qp")),
                    key=lambda m: w[m]["median_ns"])
        rows.append(("Median / p99, %s on %s (%s)" % (kbest, label, mode), "-", "%s / %s" % (
            us(w[kbest]["median_ns"]), us(w[kbest]["p99_ns"]))))
        rows.append(("Median / p99, online QP on %s" % label, "-", "%s / %s" % (
            us(w["online_qp"]["median_ns"]), us(w["online_qp"]["p99_ns"]))))
    return rows


def tab1(info, bench, md_path, png_path):
    rows = table(info, bench)
    with open(md_path, "w") as f:
        f.write("TAB. 1: numerical specifications and results (paper: MPT3 in MATLAB; "
                "flatmpc: %d cold queries on this machine)\n\n" % bench["queries"])
        f.write("| Result | Paper | flatmpc |\n|---|---|---|\n")
        for r in rows:
            f.write("| %s | %s | %s |\n" % r)
    fig, ax = plt.subplots(figsize=(11, 0.45 * len(rows) + 1))
    ax.axis("off")
    t = ax.table(cellText=[list(r) for r in rows], colLabels=["Result", "Paper", "flatmpc"],
                 loc="center", cellLoc="left", colWidths=[0.52, 0.16, 0.32])
    t.auto_set_font_size(False)
    t.set_fontsize(9)
    t.scale(1, 1.4)
    ax.set_title("TAB. 1: numerical specifications and results, the paper's beside ours")
    fig.tight_layout()
    fig.savefig(png_path, dpi=110)
    plt.close(fig)
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--flatmpc", default="build/app/flatmpc", help="the flatmpc binary")
    ap.add_argument("--store", default="data/paper.fmpc")
    ap.add_argument("--out", default="out", help="folder for the figures and CSVs")
    ap.add_argument("--bench", help="a `flatmpc bench --json` result (default: run one)")
    ap.add_argument("--queries", type=int, default=20000, help="queries when running bench")
    ap.add_argument("--steps", type=int, default=400)
    ap.add_argument("--mission", default=os.path.join(os.path.dirname(os.path.abspath(__file__)),
                                                      "..", "data", "square_mission.json"),
                    help="waypoint file flown for mission.png")
    ap.add_argument("--mission-steps", type=int, default=1000)
    a = ap.parse_args()
    if not os.path.exists(a.flatmpc):
        sys.exit("figures.py: %s not found (build first, or give --flatmpc)" % a.flatmpc)
    os.makedirs(a.out, exist_ok=True)

    info = json.loads(run([a.flatmpc, "info", "--store", a.store, "--json"]))
    runs = {}
    for method in METHODS:
        csv_path = os.path.join(a.out, "sim_%s.csv" % method)
        run([a.flatmpc, "sim", "--store", a.store, "--locator", method, "--mode", "strict",
             "--x0", PAPER_X0, "--steps", str(a.steps), "--out", csv_path, "--json"])
        runs[method] = read_csv(csv_path)
    hard_path = os.path.join(a.out, "sim_walk_hard_start.csv")
    run([a.flatmpc, "sim", "--store", a.store, "--locator", "walk", "--mode", "strict",
         "--x0", HARD_X0, "--steps", str(a.steps), "--out", hard_path, "--json"])
    hard = read_csv(hard_path)

    if a.bench:
        with open(a.bench) as f:
            bench = json.load(f)
    else:
        bench = json.loads(run([a.flatmpc, "bench", "--store", a.store, "--queries",
                                str(a.queries), "--json"]))

    mission_csv = os.path.join(a.out, "mission.csv")
    mission = json.loads(run([a.flatmpc, "sim", "--store", a.store, "--x0", "0,0,0,0,0,0",
                              "--waypoints", a.mission, "--steps", str(a.mission_steps),
                              "--out", mission_csv, "--json"]))
    with open(a.mission) as f:
        waypoints = json.load(f)["waypoints"]

    outputs = [os.path.join(a.out, n) for n in
               ("fig1_sets.png", "fig2_time_and_regions.png", "tab1.md", "tab1.png",
                "mission.png")]
    fig1(info, outputs[0])
    fig2(runs, hard, outputs[1])
    mission_figure(read_csv(mission_csv), waypoints, mission, outputs[4])
    print("mission: waypoints reached at steps %s, inputs in U: %s"
          % (mission["waypoints_reached_step"], mission["inputs_in_U"]))
    rows = tab1(info, bench, outputs[2], outputs[3])
    width = max(len(r[0]) for r in rows)
    print("TAB. 1 (paper | flatmpc)")
    for r in rows:
        print("  %-*s  %-9s | %s" % (width, r[0], r[1], r[2]))
    for p in outputs:
        print("wrote", p)


if __name__ == "__main__":
    main()

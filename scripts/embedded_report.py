#!/usr/bin/env python3
"""Compares the firmware's answers (QEMU's semihosting output) with the
library's and writes out/embedded.json: flash and RAM of the controller,
instructions per query (median / p99 / max, overall and per class), the
exporter's stated worst case, mismatches. Exit 1 when the answers disagree
beyond the float export's allowance (at most 0.2 % of states change status,
at a boundary or not, in every class together;
v, thrust, roll, pitch within 1e-3, the angles only where the thrust
exceeds 0.5 m/s^2), when any measured count exceeds the stated worst case
or what that query was counted (fmpc_evaluate_within's report: the sum of
the per-step costs it paid from its allowance),
when any step of the build with step marks (--steps-qemu) took more
instructions than the per-step cost the bound counts for it (export --json's
step_costs; that build also runs every step on its longest path at every
region's centre and facet point, fmpc_longest_paths), or, with --check-targets, when a checked footprint or time
target is missed.

Targets: flash <= 768 KiB, RAM <= 32 KiB, median on uniform states <= 5,000
and max over the sampled classes (uniform, constrained, near the bounds,
trajectories) <= 50,000 are checked. Issue 26's max <= 50,000 over every
class (the adversarial ones too) and a stated bound <= 50,000 are reported
under "open_targets" with whether they are met: today they are not
(docs/embedded.md). Issue 26's stretch targets (flash <= 512 KiB, median on
uniform states <= 2,000) are reported under "stretch_targets", not checked.

Usage: embedded_report.py --expected F --qemu F --object controller.o
       --size arm-none-eabi-size --store S --export-json F --out out/embedded.json
       [--steps-qemu F] [--check-targets]
"""
import argparse
import json
import struct
import subprocess
import sys

TARGETS = {"flash_bytes": 768 * 1024, "ram_bytes": 32 * 1024,
           "uniform_median": 5000, "sampled_max": 50000}
OPEN_TARGETS = {"adversarial_max": 50000, "stated_worst_case": 50000}
STRETCH_TARGETS = {"flash_bytes": 512 * 1024, "uniform_median": 2000}
SAMPLED = ("uniform", "constrained", "near_bounds", "trajectory")
ADVERSARIAL = ("per_region", "facet")


def percentile(values, p):
    s = sorted(values)
    return s[min(len(s) - 1, int(p * len(s)))] if s else 0


def as_float(hex_bits):
    return struct.unpack(">f", bytes.fromhex(hex_bits))[0]


def step_costs(qemu_steps, stated, per_instruction):
    """Per step the bound counts (export --json's step_costs, in the order of
    the runtime's FMPC_STEP_* marks): the most instructions it took in the
    build with step marks, and whether that is within the stated cost. A
    step no query reached (0 ticks) is unchecked, not within its cost:
    measured_max and holds are null."""
    if not qemu_steps:
        return {}
    most = {}
    for line in open(qemu_steps, errors="replace"):
        f = line.split()
        if len(f) == 3 and f[0] == "M":
            most[int(f[1])] = round(int(f[2]) / per_instruction)
    if not most:
        raise SystemExit("embedded: the build with step marks printed no step (M lines)")
    out = {}
    for i, (name, cost) in enumerate(stated.items()):
        n = most.get(i, 0) or None
        out[name] = {"stated": cost, "measured_max": n, "holds": None if n is None else n <= cost}
    return out


def spans(qemu_steps, always, per_instruction):
    """What ran between one payment from a query's allowance and the next
    (the build with step marks' FMPC_PAID: a step's work and the search's
    own around it), the most instructions per amount paid at the span's
    start and per whether it ended the query, against what pays for it: the
    amount (a query's start, -1, is paid by what every query pays, the start
    beside x and the answer: export --json's worst_case.always_paid), and a
    span that ends the query also has the answer's share. [] without
    --steps-qemu."""
    if not qemu_steps:
        return []
    out = []
    for line in open(qemu_steps, errors="replace"):
        f = line.split()
        if len(f) == 4 and f[0] == "P":
            paid, final = int(f[1]), f[2] == "1"
            n = round(int(f[3]) / per_instruction)
            allowed = (always if paid < 0 else paid) + (always if final and paid >= 0 else 0)
            out.append({"paid": paid, "final": final, "measured_max": n, "allowed": allowed,
                        "holds": n <= allowed})
    if not out:
        raise SystemExit("embedded: the build with step marks printed no spans (P lines)")
    return sorted(out, key=lambda v: (v["paid"], v["final"]))


def longest_paths(qemu_steps, regions):
    """The regions whose steps the build with step marks ran on their longest
    paths (fmpc_longest_paths, codegen/runtime/longest_paths.inc: each at its
    centre and its facet point), and of those the regions where the steering
    test took its longest way; None without --steps-qemu."""
    if not qemu_steps:
        return None
    for line in open(qemu_steps, errors="replace"):
        f = line.split()
        if len(f) == 3 and f[0] == "L":
            return {"regions": int(f[1]), "steering": int(f[2]), "of": regions}
    raise SystemExit("embedded: the build with step marks printed no longest paths (L line)")


def parse_args():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--expected", required=True)
    ap.add_argument("--qemu", required=True)
    ap.add_argument("--object", required=True)
    ap.add_argument("--size", default="arm-none-eabi-size")
    ap.add_argument("--store", default="")
    ap.add_argument("--export-json", required=True,
                    help="flatmpc export --json's summary (the stated worst case)")
    ap.add_argument("--out", required=True)
    ap.add_argument("--steps-qemu", default="",
                    help="the output of the build with step marks (FMPC_MARK)")
    ap.add_argument("--check-targets", action="store_true")
    return ap.parse_args()


def read_firmware(path):
    """The firmware's semihosting output: the calibration (ticks, instructions),
    one answer a query (status, region, ticks, six IEEE-754 words, the
    instructions counted, out of allowance) and the stack's high-water mark;
    None where a line is missing."""
    calib, answers, stack = None, [], None
    for line in open(path, errors="replace"):
        f = line.split()
        if not f:
            continue
        if f[0] == "C":
            calib = (int(f[1]), int(f[2]))
        elif f[0] == "Q":
            answers.append(f[1:])
        elif f[0] == "S":
            stack = int(f[1])
    return calib, answers, stack


def compare(expected, answers, per_instruction):
    """Every answer against the library's, and each query's instructions."""
    c = {"changed": 0, "off": 0, "worst": 0.0, "changed_by_class": {}, "off_by_class": {},
         # within float's resolution of a boundary: either status holds
         "boundary_changes": 0, "instr": [], "by_class": {}, "first": [],
         # queries that took more than they were counted; the most of its
         # count any query took; queries out of their allowance, by class
         "over_count": 0, "most_of_count": 0.0, "ran_out_by_class": {}}
    for e, q in zip(expected, answers):
        kind, status, region = e[0], int(e[1]), int(e[2])
        n = round(int(q[2]) / per_instruction)
        c["instr"].append(n)
        c["by_class"].setdefault(kind, []).append(n)
        counted, ran_out = int(q[9]), int(q[10])
        c["over_count"] += n > counted
        c["most_of_count"] = max(c["most_of_count"], n / max(counted, 1))
        c["ran_out_by_class"][kind] = c["ran_out_by_class"].get(kind, 0) + ran_out
        if int(q[0]) != status:
            c["changed_by_class"][kind] = c["changed_by_class"].get(kind, 0) + 1
            if len(e) > 9 and e[9] == "1":
                c["boundary_changes"] += 1
            else:
                c["changed"] += 1
            continue
        if status != 0:
            continue
        lib = [float(v) for v in e[3:9]]
        got = [as_float(h) for h in q[3:9]]
        err = max(abs(lib[i] - got[i]) for i in range(4))
        if lib[3] > 0.5:
            err = max(err, abs(lib[4] - got[4]), abs(lib[5] - got[5]))
        c["worst"] = max(c["worst"], err)
        if err > 1e-3:
            c["off_by_class"][kind] = c["off_by_class"].get(kind, 0) + 1
            c["off"] += 1
            if len(c["first"]) < 5:
                c["first"].append({"region": region, "answered": int(q[1]), "error": err})
    return c


def build_report(a, c, footprint, stack, per_instruction, stated, steps, paths, paid,
                 over_bound):
    text, data, bss = footprint
    instr, by_class = c["instr"], c["by_class"]

    def worst_of(kinds):
        return max((max(by_class[k]) for k in kinds if k in by_class), default=0)
    measured = {"flash_bytes": text + data, "ram_bytes": data + bss + stack,
                "uniform_median": percentile(by_class.get("uniform", [0]), 0.5),
                "sampled_max": worst_of(SAMPLED)}
    open_measured = {"adversarial_max": worst_of(ADVERSARIAL),
                     "stated_worst_case": stated["instructions"]}
    report = {
        "store": a.store,
        "queries": len(instr),
        "flash_bytes": text + data,
        "ram_bytes": data + bss + stack,
        "stack_high_water_bytes": stack,
        "instructions_median": percentile(instr, 0.5),
        "instructions_p99": percentile(instr, 0.99),
        "instructions_max": max(instr),
        "by_class": {k: {"queries": len(v), "median": percentile(v, 0.5),
                         "p99": percentile(v, 0.99), "max": max(v),
                         "status_changed": c["changed_by_class"].get(k, 0),
                         "control_mismatches": c["off_by_class"].get(k, 0),
                         "out_of_allowance": c["ran_out_by_class"].get(k, 0)}
                     for k, v in sorted(by_class.items())},
        "status_changed": c["changed"],
        "status_changed_at_the_boundary": c["boundary_changes"],
        "control_mismatches": c["off"],
        "worst_control_error": c["worst"],
        "first_mismatches": c["first"],
        "ticks_per_instruction": per_instruction,
        "worst_case": stated,
        "queries_over_worst_case": over_bound,
        # each query against what it was counted (the costs it paid)
        "queries_over_their_count": c["over_count"],
        "most_of_its_count_taken": round(c["most_of_count"], 4),
        "step_costs": steps,
        "longest_paths": paths,
        "spans_between_payments": paid,
        "targets": {k: {"target": v, "measured": measured[k], "met": measured[k] <= v}
                    for k, v in TARGETS.items()},
        "open_targets": {k: {"target": v, "measured": open_measured[k],
                             "met": open_measured[k] <= v}
                         for k, v in OPEN_TARGETS.items()},
        "stretch_targets": {k: {"target": v, "measured": measured[k], "met": measured[k] <= v}
                            for k, v in STRETCH_TARGETS.items()},
    }
    report["meets_targets"] = all(t["met"] for t in report["targets"].values())
    # Every class is held to the allowance (the facet points too, since
    # session 27), and every status change counts, at a boundary or not.
    queries = sum(len(v) for v in by_class.values())
    report["correct"] = (c["changed"] + c["boundary_changes"] <= queries // 500
                         and c["off"] == 0)
    return report


def print_summary(r):
    print(f"embedded: {r['queries']} queries; flash {r['flash_bytes']} B, RAM {r['ram_bytes']} B "
          f"(stack {r['stack_high_water_bytes']} B); instructions median "
          f"{r['instructions_median']}, p99 {r['instructions_p99']}, max "
          f"{r['instructions_max']}; {r['status_changed']} status changes (and "
          f"{r['status_changed_at_the_boundary']} within float's resolution of a boundary), "
          f"{r['control_mismatches']} control mismatches (worst {r['worst_control_error']:.3g})")
    for k, v in sorted(r["by_class"].items()):
        print(f"embedded:   {k:12s} {v['queries']:6d} queries, instructions median {v['median']}, "
              f"p99 {v['p99']}, max {v['max']}; {v['status_changed']} status changes, "
              f"{v['control_mismatches']} control mismatches, {v['out_of_allowance']} out of "
              f"allowance")
    stated = r["worst_case"]
    print(f"embedded: stated worst case {stated['instructions']} instructions "
          f"({stated['depth']} walk steps, {stated['kkt_solves']} KKT solves); "
          f"{r['queries_over_worst_case']} queries over it; {r['queries_over_their_count']} "
          f"over what they were counted (at most {100 * r['most_of_its_count_taken']:.1f} % of "
          f"it taken)")
    for k, v in r["step_costs"].items():
        measured = ("not reached by the workload, unchecked" if v["measured_max"] is None
                    else f"at most {v['measured_max']} instructions measured")
        print(f"embedded: step {k:12s} {measured}, {v['stated']} counted by the bound")
    paid = r["spans_between_payments"]
    if paid:
        worst = max(paid, key=lambda v: v["measured_max"] / v["allowed"])
        print(f"embedded: {len(paid)} kinds of span between payments, "
              f"{sum(1 for v in paid if not v['holds'])} over what paid for them (the fullest "
              f"{worst['measured_max']} of {worst['allowed']}, after paying {worst['paid']})")
    paths = r["longest_paths"]
    if paths:
        print(f"embedded: every step ran its longest path at {paths['regions']} of the "
              f"{paths['of']} regions (the steering test's at {paths['steering']})")
    for kind in ("open", "stretch"):
        for k, t in r[f"{kind}_targets"].items():
            print(f"embedded: {kind} target {k} <= {t['target']}: {t['measured']} "
                  f"({'met' if t['met'] else 'not met'})")


def main():
    a = parse_args()
    expected = [line.split() for line in open(a.expected) if line.strip()]
    calib, answers, stack = read_firmware(a.qemu)
    if calib is None or stack is None or len(answers) != len(expected):
        print(f"embedded: the firmware's output is incomplete ({len(answers)} of "
              f"{len(expected)} answers)", file=sys.stderr)
        return 1
    per_instruction = calib[0] / calib[1]  # SysTick ticks per instruction
    sizes = subprocess.run([a.size, "-B", a.object], capture_output=True, text=True,
                           check=True).stdout.splitlines()[1].split()
    footprint = (int(sizes[0]), int(sizes[1]), int(sizes[2]))  # text, data, bss

    c = compare(expected, answers, per_instruction)
    exported = json.load(open(a.export_json))
    stated = exported["worst_case"]
    steps = step_costs(a.steps_qemu, exported.get("step_costs", {}), per_instruction)
    steps_over = [k for k, v in steps.items() if v["holds"] is False]
    paths = longest_paths(a.steps_qemu, exported.get("regions"))
    if a.steps_qemu and "always_paid" not in stated:
        raise SystemExit("embedded: export --json states no worst_case.always_paid")
    paid = spans(a.steps_qemu, stated.get("always_paid"), per_instruction)
    paid_over = [v for v in paid if not v["holds"]]
    over_bound = sum(1 for n in c["instr"] if n > stated["instructions"])
    report = build_report(a, c, footprint, stack, per_instruction, stated, steps, paths, paid,
                          over_bound)
    with open(a.out, "w") as f:
        json.dump(report, f, indent=2)
        f.write("\n")
    print_summary(report)
    if over_bound:
        print("embedded: a measured count exceeds the exporter's stated worst case",
              file=sys.stderr)
        return 1
    if report["queries_over_their_count"]:
        print("embedded: a query took more instructions than the costs it paid from its "
              "allowance", file=sys.stderr)
        return 1
    if paid_over:
        print("embedded: more ran between payments than was paid: " +
              ", ".join(f"{v['measured_max']} after paying {v['paid']}" for v in paid_over),
              file=sys.stderr)
        return 1
    if steps_over:
        print(f"embedded: a step took more instructions than the bound counts for it: "
              f"{', '.join(steps_over)}", file=sys.stderr)
        return 1
    if not report["correct"]:
        print("embedded: the firmware's answers disagree with the library", file=sys.stderr)
        return 1
    if a.check_targets and not report["meets_targets"]:
        print("embedded: a footprint or time target is missed (see targets in the JSON)",
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())

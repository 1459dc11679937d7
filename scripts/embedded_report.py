#!/usr/bin/env python3
"""Compares the firmware's answers (QEMU's semihosting output) with the
library's and writes out/embedded.json: flash and RAM of the controller,
instructions per query (median / p99 / max, overall and per class),
mismatches. Exit 1 when the answers disagree beyond the float export's
allowance (at most 0.2 % of states change status; v, thrust, roll, pitch
within 1e-3, the angles only where the thrust exceeds 1e-2), or, with
--check-targets, when a footprint or time target is missed.

Usage: embedded_report.py --expected F --qemu F --object controller.o
       --size arm-none-eabi-size --store S --out out/embedded.json
"""
import argparse
import json
import struct
import subprocess
import sys

TARGETS = {"flash_bytes": 768 * 1024, "ram_bytes": 32 * 1024,
           "instructions_median": 5000, "instructions_max": 50000}


def percentile(values, p):
    s = sorted(values)
    return s[min(len(s) - 1, int(p * len(s)))] if s else 0


def as_float(hex_bits):
    return struct.unpack(">f", bytes.fromhex(hex_bits))[0]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--expected", required=True)
    ap.add_argument("--qemu", required=True)
    ap.add_argument("--object", required=True)
    ap.add_argument("--size", default="arm-none-eabi-size")
    ap.add_argument("--store", default="")
    ap.add_argument("--out", required=True)
    ap.add_argument("--check-targets", action="store_true")
    a = ap.parse_args()

    expected = [line.split() for line in open(a.expected) if line.strip()]
    calib = None
    answers, stack = [], None
    for line in open(a.qemu, errors="replace"):
        f = line.split()
        if not f:
            continue
        if f[0] == "C":
            calib = (int(f[1]), int(f[2]))
        elif f[0] == "Q":
            answers.append(f[1:])
        elif f[0] == "S":
            stack = int(f[1])
    if calib is None or stack is None or len(answers) != len(expected):
        print(f"embedded: the firmware's output is incomplete ({len(answers)} of "
              f"{len(expected)} answers)", file=sys.stderr)
        return 1
    per_instruction = calib[0] / calib[1]  # SysTick ticks per instruction

    sizes = subprocess.run([a.size, "-B", a.object], capture_output=True, text=True,
                           check=True).stdout.splitlines()[1].split()
    text, data, bss = int(sizes[0]), int(sizes[1]), int(sizes[2])

    changed, off, worst = 0, 0, 0.0
    instr, by_class = [], {}
    first = []
    for e, q in zip(expected, answers):
        kind, status, region = e[0], int(e[1]), int(e[2])
        n = round(int(q[2]) / per_instruction)
        instr.append(n)
        by_class.setdefault(kind, []).append(n)
        if int(q[0]) != status:
            changed += 1
            continue
        if status != 0:
            continue
        lib = [float(v) for v in e[3:9]]
        got = [as_float(h) for h in q[3:9]]
        err = max(abs(lib[i] - got[i]) for i in range(4))
        if lib[3] > 1e-2:
            err = max(err, abs(lib[4] - got[4]), abs(lib[5] - got[5]))
        worst = max(worst, err)
        if err > 1e-3:
            off += 1
            if len(first) < 5:
                first.append({"region": region, "answered": int(q[1]), "error": err})

    total = len(expected)
    report = {
        "store": a.store,
        "queries": total,
        "flash_bytes": text + data,
        "ram_bytes": data + bss + stack,
        "stack_high_water_bytes": stack,
        "instructions_median": percentile(instr, 0.5),
        "instructions_p99": percentile(instr, 0.99),
        "instructions_max": max(instr),
        "by_class": {k: {"queries": len(v), "median": percentile(v, 0.5),
                         "p99": percentile(v, 0.99), "max": max(v)}
                     for k, v in sorted(by_class.items())},
        "status_changed": changed,
        "control_mismatches": off,
        "worst_control_error": worst,
        "first_mismatches": first,
        "ticks_per_instruction": per_instruction,
        "targets": TARGETS,
    }
    report["meets_targets"] = all(report[k] <= v for k, v in TARGETS.items())
    report["correct"] = changed <= total // 500 and off == 0
    with open(a.out, "w") as f:
        json.dump(report, f, indent=2)
        f.write("\n")
    print(f"embedded: {total} queries; flash {text + data} B, RAM {data + bss + stack} B "
          f"(stack {stack} B); instructions median {report['instructions_median']}, "
          f"p99 {report['instructions_p99']}, max {report['instructions_max']}; "
          f"{changed} status changes, {off} control mismatches (worst {worst:.3g})")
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

#!/usr/bin/env bash
# The explicit law on the Crazyflie's microcontroller (STM32F405, Cortex-M4F),
# emulated by QEMU's netduinoplus2: exports the float controller, cross-
# compiles it with the start-up code and linker script of embedded/firmware,
# runs the workload (uniform, constrained, near the bounds of X, closed-loop
# trajectories with hints, and the adversarial classes: the Chebyshev centre
# of every region and a point just inside a facet of each) under -icount
# shift=0 so that SysTick counts executed instructions, compares every answer
# with the library, checks every count against the worst case the exporter
# states (flatmpc export --json), runs the workload again with the step marks
# compiled in (FMPC_MARK) to check each step's most instructions against the
# cost the bound counts for it (there, and on each step's longest path at
# every region's centre and facet point, FMPC_LONGEST_PATHS) and every span
# between two payments from a query's allowance against what paid for it
# (FMPC_PAID), and writes out/embedded.json (flash, RAM, instructions median
# / p99 / max per class, the bound, the steps, the spans, mismatches).
#
# Usage: scripts/embedded.sh [--build-dir build] [--store data/paper.fmpc]
#        [--config data/paper.json] [--out out/embedded.json] [--check-targets]
#        [--flash-budget KIB]   (flatmpc export's, default 768)
#        [--max-instructions N] (flatmpc export's: a query's allowance, the
#                                stated bound; default the export's)
# The store is built from --config when missing. Exit 1 when the answers
# disagree, a count exceeds the bound, a step its cost or a span its payment (or, with
# --check-targets, when a target is missed).
set -euo pipefail
cd "$(dirname "$0")/.."

build=build store=data/paper.fmpc config=data/paper.json out=out/embedded.json check=() budget=768
allowance=()
while [ $# -gt 0 ]; do
  case "$1" in
    --build-dir) build=$2; shift 2 ;;
    --store) store=$2; shift 2 ;;
    --config) config=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    --check-targets) check=(--check-targets); shift ;;
    --flash-budget) budget=$2; shift 2 ;;
    --max-instructions) allowance=(--max-instructions "$2"); shift 2 ;;
    -h|--help) sed -n '2,25p' "$0"; exit 0 ;;
    *) echo "embedded.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
  esac
done

if ! command -v arm-none-eabi-gcc >/dev/null || ! command -v qemu-system-arm >/dev/null; then
  bash scripts/setup.sh
fi
for tool in "$build/app/flatmpc" "$build/embedded/flatmpc_embedded_workload"; do
  [ -x "$tool" ] || { echo "embedded.sh: $tool is missing: build first (see README)" >&2; exit 2; }
done
if [ ! -f "$store" ]; then
  "$build/app/flatmpc" build --config "$config" --out "$store"
fi

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
mkdir -p "$(dirname "$out")"
"$build/app/flatmpc" export --store "$store" --out "$work" --precision float \
  --flash-budget "$budget" "${allowance[@]}" --json >"$work/export.json"
echo "embedded.sh: exported $(cat "$work/export.json")"
"$build/embedded/flatmpc_embedded_workload" --store "$store" --out "$work"

flags=(-mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard -O2 -std=c99
       -ffunction-sections -fdata-sections -Wall -Wextra -Werror)
fw=embedded/firmware
arm-none-eabi-gcc "${flags[@]}" -I"$work" -c "$fw/main.c" -o "$work/main.o"
arm-none-eabi-gcc "${flags[@]}" -c "$fw/startup.c" -o "$work/startup.o"

# Builds the firmware with the controller compiled with the extra flags
# given, runs the workload on it and leaves QEMU's semihosting output
# (standard error) in $work/qemu$1.out. The firmware reads the workload
# (workload.bin) through semihosting too. Bounded in time: the workload
# takes well under a minute.
run_firmware() {
  local tag=$1
  shift
  arm-none-eabi-gcc "${flags[@]}" "$@" -c "$work/flatmpc_controller.c" \
    -o "$work/controller$tag.o"
  arm-none-eabi-gcc "${flags[@]}" -nostartfiles -T "$fw/stm32f405.ld" -Wl,--gc-sections \
    "$work/main.o" "$work/startup.o" "$work/controller$tag.o" -lm -o "$work/firmware$tag.elf"
  if ! timeout 600 qemu-system-arm -M netduinoplus2 -nographic -monitor none -serial none \
      -semihosting-config enable=on,target=native -icount shift=0 \
      -kernel "$work/firmware$tag.elf" >"$work/qemu$tag.stdout" 2>"$work/qemu$tag.out"; then
    echo "embedded.sh: the firmware${tag:+ ($tag)} did not finish (QEMU failed or a fault);" \
      "last lines:" >&2
    tail -3 "$work/qemu$tag.out" >&2
    exit 1
  fi
}
run_firmware ""
# Again with the step marks compiled in (FMPC_MARK, codegen/runtime/kkt.inc):
# the most instructions each step the stated bound counts took, checked
# against the per-step costs the bound uses. The marks' own calls are
# counted in, so the figures are a little high; the first run's counts are
# the plain build's.
run_firmware _steps '-DFMPC_MARK(step,phase)=fmpc_mark(step,phase)' \
  '-DFMPC_PAID(cost)=fmpc_paid(cost)' -DFMPC_LONGEST_PATHS
python3 scripts/embedded_report.py --expected "$work/expected.txt" --qemu "$work/qemu.out" \
  --steps-qemu "$work/qemu_steps.out" \
  --object "$work/controller.o" --store "$store" --export-json "$work/export.json" \
  --out "$out" "${check[@]}"
echo "embedded.sh: wrote $out"

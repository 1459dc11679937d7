/* The exported controller on the STM32F405 under QEMU: runs every query of
   the workload (workload.bin, from flatmpc_embedded_workload, read from the
   host through semihosting a block at a time, so that its size is not
   bound by the board's flash; workload.h names it), times each
   fmpc_evaluate call with SysTick, asks fmpc_evaluate_within (untimed,
   with the stated bound as its allowance, as fmpc_evaluate has) what the
   same query was counted, and prints, through semihosting, one line a
   query (status, region, SysTick ticks, the IEEE-754 bits of v1 v2 v3
   thrust roll pitch in hex, then the instructions the query was counted
   and whether it ran out of its allowance), then the calibration, the
   stack high-water mark, and in the build with step marks each step's most
   ticks and the regions whose steps ran their longest paths. Under qemu -icount shift=0 SysTick advances with executed
   instructions, so ticks are converted to instructions by the calibration
   loop of a known instruction count. */
#include <stdint.h>

#include "flatmpc_controller.h"
#include "workload.h"

#define SYST_CSR (*(volatile uint32_t*)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t*)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t*)0xE000E018u)

uint32_t stack_high_water(void);

/* The step marks of a controller built with FMPC_MARK defined
   (scripts/embedded.sh's second run): the most SysTick ticks each step took,
   printed at the end as "M step ticks". Phase 1 starts a step, 0 ends it, 2
   ends one and starts the next. Unreferenced, and so left out by the
   linker, in the first run's build. */
#define MAX_STEPS 32
static uint32_t step_at[MAX_STEPS], step_most[MAX_STEPS];
static int steps_marked;
void fmpc_mark(int step, int phase);
void fmpc_mark(int step, int phase) {
  const uint32_t now = SYST_CVR;
  if (step < 0 || step >= MAX_STEPS) return;
  if (phase != 1) {
    const uint32_t d = (step_at[step] - now) & 0xFFFFFFu;
    if (d > step_most[step]) step_most[step] = d;
  }
  step_at[step] = now;
  steps_marked = 1;
}

/* The controller of the build with step marks also has fmpc_longest_paths
   (FMPC_LONGEST_PATHS, codegen/runtime/longest_paths.inc): every step the
   bound counts, run on its longest path for a region at a state, here each
   region at its centre and at its facet point (longest.bin, from
   flatmpc_embedded_workload), after the queries. Weak: in the first run's
   build it is absent (null), and not called. Printed at the end as
   "L regions steering": the regions it ran for, and those where the
   steering test took its longest way. */
int fmpc_longest_paths(int32_t r, const fmpc_real x[6], fmpc_real psi) __attribute__((weak));
static uint8_t walked[(FMPC_REGIONS + 7) / 8], steering[(FMPC_REGIONS + 7) / 8];

static void longest_paths(int32_t r, const fmpc_real x[6], fmpc_real psi) {
  const int how = fmpc_longest_paths(r, x, psi);
  if (how > 0) walked[r / 8] |= (uint8_t)(1u << (r % 8));
  if (how > 1) steering[r / 8] |= (uint8_t)(1u << (r % 8));
}

static uint32_t bits_set(const uint8_t* bits, uint32_t n) {
  uint32_t i, k = 0;
  for (i = 0; i < n; ++i) k += (bits[i / 8] >> (i % 8)) & 1u;
  return k;
}

/* With FMPC_PAID (the same build): what ran between one payment from a
   query's allowance and the next, the most ticks per amount paid at the
   span's start (-1: the query's start, before any payment) and per
   whether the span ended the query, printed as "P paid final ticks". Only
   within fmpc_evaluate_within's call in the query loop (spans_open). */
#define MAX_PAID 128
static int32_t paid_cost[MAX_PAID];
static uint8_t paid_final[MAX_PAID];
static uint32_t paid_most[MAX_PAID];
static int paid_kinds, spans_open;
static uint32_t span_at;
static int32_t span_paid;

static void close_span(int final) {
  const uint32_t now = SYST_CVR, d = (span_at - now) & 0xFFFFFFu;
  int k;
  for (k = 0; k < paid_kinds && !(paid_cost[k] == span_paid && paid_final[k] == final); ++k) {
  }
  if (k == paid_kinds && paid_kinds < MAX_PAID) {
    paid_cost[k] = span_paid;
    paid_final[k] = (uint8_t)final;
    paid_most[k] = 0;
    ++paid_kinds;
  }
  if (k < paid_kinds && d > paid_most[k]) paid_most[k] = d;
}

void fmpc_paid(int32_t cost);
void fmpc_paid(int32_t cost) {
  if (!spans_open) return;
  close_span(0);
  span_paid = cost;
  span_at = SYST_CVR;
}

static int semihost(int op, const void* arg) {
  register int r0 __asm("r0") = op;
  register const void* r1 __asm("r1") = arg;
  __asm volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
  return r0;
}

void semihost_exit(int code) {
  /* ADP_Stopped_ApplicationExit, or RunTimeErrorUnknown: QEMU exits 0 or 1. */
  semihost(0x18, (const void*)(code == 0 ? 0x20026 : 0x20023));
  for (;;) {
  }
}

/* SYS_OPEN, SYS_READ, SYS_CLOSE. */
static int host_open(const char* name, int len) {
  const int args[3] = {(int)name, 1 /* "rb" */, len};
  return semihost(0x01, args);
}
static int host_read(int handle, void* buf, int len) {
  const int args[3] = {handle, (int)buf, len};
  return len - semihost(0x06, args); /* SYS_READ returns the bytes not read */
}
static void host_close(int handle) { (void)semihost(0x02, &handle); }

static char line[160];
static int pos;

static void put_char(char c) { line[pos++] = c; }
static void put_uint(uint32_t v) {
  char buf[12];
  int n = 0;
  do {
    buf[n++] = (char)('0' + v % 10);
    v /= 10;
  } while (v);
  while (n) put_char(buf[--n]);
}
static void put_int(int32_t v) {
  if (v < 0) {
    put_char('-');
    put_uint((uint32_t)(-(v + 1)) + 1u);
  } else {
    put_uint((uint32_t)v);
  }
}
static void put_hex(uint32_t v) {
  int i;
  for (i = 7; i >= 0; --i) put_char("0123456789abcdef"[(v >> (4 * i)) & 0xF]);
}
static void put_real(fmpc_real r) {
  union {
    float f;
    uint32_t u;
  } b;
  b.f = (float)r;
  put_hex(b.u);
}
static void flush(void) {
  put_char('\n');
  put_char('\0');
  semihost(0x04, line);
  pos = 0;
}

static uint32_t ticks_between(uint32_t start, uint32_t end) { return (start - end) & 0xFFFFFFu; }

/* 2 * n + a few instructions. */
static void __attribute__((noinline)) known_loop(uint32_t n) {
  __asm volatile(
      "1: subs %0, %0, #1\n"
      "   bne 1b\n"
      : "+r"(n)
      :
      : "cc");
}

/* "C ticks instructions": the ticks of a loop of a known instruction count. */
static void print_tick_calibration(void) {
  uint32_t t0, t1;
  t0 = SYST_CVR;
  known_loop(100000u);
  t1 = SYST_CVR;
  put_char('C');
  put_char(' ');
  put_uint(ticks_between(t0, t1));
  put_char(' ');
  put_uint(200000u);
  flush();
}

/* One query: fmpc_evaluate timed, then fmpc_evaluate_within (untimed, its
   spans between payments kept) for what it was counted; its "Q" line. */
static void run_query(const fmpc_query* q) {
  fmpc_real x[6];
  fmpc_output out = {-7, {0, 0, 0}, 0, 0, 0}, again;
  fmpc_spending spending = {0, 0};
  uint32_t t0, t1;
  int k, status;
  for (k = 0; k < 6; ++k) x[k] = q->x[k];
  t0 = SYST_CVR;
  status = fmpc_evaluate(x, q->psi, q->hint, &out);
  t1 = SYST_CVR;
  span_paid = -1;
  spans_open = 1;
  span_at = SYST_CVR;
  (void)fmpc_evaluate_within(x, q->psi, q->hint, FMPC_MAX_INSTRUCTIONS, &again, &spending);
  close_span(1);
  spans_open = 0;
  put_char('Q');
  put_char(' ');
  put_int(status);
  put_char(' ');
  put_int(out.region);
  put_char(' ');
  put_uint(ticks_between(t0, t1));
  put_char(' ');
  put_real(out.v[0]);
  put_char(' ');
  put_real(out.v[1]);
  put_char(' ');
  put_real(out.v[2]);
  put_char(' ');
  put_real(out.thrust);
  put_char(' ');
  put_real(out.roll);
  put_char(' ');
  put_real(out.pitch);
  put_char(' ');
  put_int(spending.spent);
  put_char(' ');
  put_int(spending.out_of_allowance);
  flush();
}

/* The next records of a host file into buf (at most bytes), whole records
   of size bytes each: their number; a short or failed read ends the run. */
static uint32_t read_records(int file, void* buf, int bytes, int size) {
  const int got = host_read(file, buf, bytes);
  if (got <= 0 || got % size != 0) semihost_exit(1);
  return (uint32_t)(got / size);
}

/* Every query of workload.bin, read a block at a time. */
static void run_queries(void) {
  static fmpc_query block[64];
  const int file = host_open(FMPC_WORKLOAD_FILE, (int)sizeof FMPC_WORKLOAD_FILE - 1);
  uint32_t done = 0, k, n;
  if (file < 0) semihost_exit(1);
  while (done < FMPC_WORKLOAD_SIZE) {
    n = read_records(file, block, (int)sizeof block, (int)sizeof block[0]);
    for (k = 0; k < n; ++k) run_query(&block[k]);
    done += n;
  }
  host_close(file);
}

/* The build with step marks: every region's steps on their longest paths,
   at the states of longest.bin. */
static void run_longest_paths(void) {
  static fmpc_region_state states[32];
  const int file = host_open(FMPC_LONGEST_FILE, (int)sizeof FMPC_LONGEST_FILE - 1);
  uint32_t done = 0, k, n;
  if (file < 0) semihost_exit(1);
  while (done < FMPC_LONGEST_SIZE) {
    n = read_records(file, states, (int)sizeof states, (int)sizeof states[0]);
    for (k = 0; k < n; ++k) {
      fmpc_real x[6];
      int c;
      for (c = 0; c < 6; ++c) x[c] = states[k].x[c];
      if (states[k].region >= 0 && states[k].region < FMPC_REGIONS)
        longest_paths(states[k].region, x, states[k].psi);
    }
    done += n;
  }
  host_close(file);
}

/* The "P", "L" and "M" lines: spans between payments, the longest paths'
   regions, the steps' most ticks (the last two in the build with marks). */
static void print_steps(void) {
  int i;
  for (i = 0; i < paid_kinds; ++i) {
    put_char('P');
    put_char(' ');
    put_int(paid_cost[i]);
    put_char(' ');
    put_uint(paid_final[i]);
    put_char(' ');
    put_uint(paid_most[i]);
    flush();
  }
  if (fmpc_longest_paths) {
    put_char('L');
    put_char(' ');
    put_uint(bits_set(walked, FMPC_REGIONS));
    put_char(' ');
    put_uint(bits_set(steering, FMPC_REGIONS));
    flush();
  }
  for (i = 0; steps_marked && i < MAX_STEPS; ++i) {
    put_char('M');
    put_char(' ');
    put_uint((uint32_t)i);
    put_char(' ');
    put_uint(step_most[i]);
    flush();
  }
}

int main(void) {
  SYST_RVR = 0xFFFFFFu;
  SYST_CVR = 0;
  SYST_CSR = 5u; /* processor clock, enabled, no interrupt */
  print_tick_calibration();
  run_queries();
  if (fmpc_longest_paths) run_longest_paths();
  put_char('S');
  put_char(' ');
  put_uint(stack_high_water());
  flush();
  print_steps();
  return 0;
}

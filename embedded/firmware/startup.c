/* Start-up for the STM32F405 (Cortex-M4F): the vector table, .data and .bss
   set up, the FPU enabled, the stack painted for its high-water mark. */
#include <stdint.h>

extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss, _sstack, _estack;
int main(void);
void reset_handler(void);
void fault_handler(void);

#define STACK_PAINT 0xC0FFEE11u

__attribute__((section(".isr_vector"), used)) static const void* const vectors[16] = {
    &_estack,       (void*)reset_handler, (void*)fault_handler, (void*)fault_handler,
    (void*)fault_handler, (void*)fault_handler, (void*)fault_handler, 0,
    0,              0,                    0,                    (void*)fault_handler,
    (void*)fault_handler, 0,              (void*)fault_handler, (void*)fault_handler,
};

void semihost_exit(int code);

void fault_handler(void) { semihost_exit(3); }

void reset_handler(void) {
  uint32_t *src = &_sidata, *dst = &_sdata;
  volatile uint32_t* p;
  while (dst < &_edata) *dst++ = *src++;
  for (dst = &_sbss; dst < &_ebss; ++dst) *dst = 0;
  /* CP10 and CP11 full access: the single-precision FPU. */
  *(volatile uint32_t*)0xE000ED88u |= 0xFu << 20;
  __asm volatile("dsb\n isb");
  /* Paint the stack below the current frame (with a margin). */
  for (p = &_sstack; p < (uint32_t*)((uintptr_t)&_estack - 256); ++p) *p = STACK_PAINT;
  semihost_exit(main());
}

/* The deepest stack use since start-up, in bytes. */
uint32_t stack_high_water(void) {
  const uint32_t* p = &_sstack;
  while (p < &_estack && *p == STACK_PAINT) ++p;
  return (uint32_t)((uintptr_t)&_estack - (uintptr_t)p);
}

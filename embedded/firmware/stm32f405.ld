/* STM32F405 (the Crazyflie 2.x's MCU, QEMU's netduinoplus2): 1 MiB flash at
   0x08000000, 128 KiB SRAM at 0x20000000. The stack is the top 16 KiB of
   SRAM (painted at start-up to measure its high-water mark). */
MEMORY
{
  FLASH (rx) : ORIGIN = 0x08000000, LENGTH = 1024K
  RAM (rwx)  : ORIGIN = 0x20000000, LENGTH = 128K
}

_stack_size = 16K;
_estack = ORIGIN(RAM) + LENGTH(RAM);

SECTIONS
{
  .isr_vector : { KEEP(*(.isr_vector)) } > FLASH
  .text : { *(.text*) *(.rodata*) . = ALIGN(4); } > FLASH
  .ARM.exidx : { *(.ARM.exidx*) } > FLASH
  _sidata = LOADADDR(.data);
  .data : { _sdata = .; *(.data*) . = ALIGN(4); _edata = .; } > RAM AT > FLASH
  .bss (NOLOAD) : { _sbss = .; *(.bss*) *(COMMON) . = ALIGN(4); _ebss = .; } > RAM
  .stack (NOLOAD) : { . = ORIGIN(RAM) + LENGTH(RAM) - _stack_size; _sstack = .; } > RAM
}

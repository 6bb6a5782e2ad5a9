/* QEMU mps2-an386 (Cortex-M4F), sized like an STM32F405-class flight
 * controller as firmware/qemu-cortex-m4/memory.x: 1 MiB "flash" at 0
 * (the CPU boots from the vector table there), 192 KiB RAM, 16 KiB stack. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 1024K
  RAM   : ORIGIN = 0x20000000, LENGTH = 192K
}
ENTRY(Reset_Handler)
_stack_size = 16K;
SECTIONS
{
  .isr_vector : { KEEP(*(.isr_vector)) } > FLASH
  .text : { *(.text*) *(.rodata*) . = ALIGN(4); } > FLASH
  .ARM.exidx : { *(.ARM.exidx*) } > FLASH
  _sidata = LOADADDR(.data);
  .data : { . = ALIGN(4); _sdata = .; *(.data*) . = ALIGN(4); _edata = .; } > RAM AT > FLASH
  .bss (NOLOAD) : { . = ALIGN(4); _sbss = .; *(.bss*) *(COMMON) . = ALIGN(4); _ebss = .; } > RAM
  .heap (NOLOAD) : { . = ALIGN(8); end = .; _end = .; __end__ = .; . += 16K; } > RAM
  .stack (NOLOAD) : { . = ALIGN(8); _stack_bottom = .; . += _stack_size; _stack_top = .; } > RAM
}

/* Sized like an STM32F405-class flight controller: 1 MiB flash, 192 KiB RAM.
 *
 * QEMU's mps2-an386 (Cortex-M4F) and mps2-an500 (Cortex-M7) share one memory
 * map: 4 MiB ZBT SSRAM1 at 0x0000_0000 (the CPU boots from its vector table
 * there) and 4 MiB SSRAM2/3 at 0x2000_0000. The image uses the first 1 MiB of
 * the former as "flash" and the first 192 KiB of the latter as RAM, so one ELF
 * runs on both boards.
 */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 1024K
  RAM   : ORIGIN = 0x20000000, LENGTH = 192K
}

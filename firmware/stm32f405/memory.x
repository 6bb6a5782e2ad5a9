/* STM32F405RG / STM32F405VG (RM0090): 1 MiB flash at 0x0800_0000 (aliased
 * at 0 at boot), 112 KiB SRAM1 + 16 KiB SRAM2, contiguous at 0x2000_0000.
 * The 64 KiB CCM RAM at 0x1000_0000 is not used. QEMU's netduinoplus2 has
 * the same flash and (at least) this RAM at the same addresses.
 */
MEMORY
{
  FLASH : ORIGIN = 0x08000000, LENGTH = 1024K
  RAM   : ORIGIN = 0x20000000, LENGTH = 128K
}

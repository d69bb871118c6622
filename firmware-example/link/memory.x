/* mps2-an385 (Cortex-M3) and mps2-an386 (Cortex-M4F) map flash at 0x00000000 and SRAM at
   0x20000000 (4 MiB each); the lengths are those of a modest part (256 KiB flash, 64 KiB RAM),
   so that the link proves the firmware fits. build.rs writes this file into its OUT_DIR as
   memory.x, with the RAM length from FIRMWARE_RAM_KIB for the larger sizes of
   scripts/firmware-sizes (a memory.x in the package root would shadow it: the linker looks
   there first). */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 256K
  RAM   : ORIGIN = 0x20000000, LENGTH = 64K
}

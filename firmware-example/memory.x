/* mps2-an386 maps flash at 0x00000000 and SRAM at 0x20000000; the lengths are those of a
   modest part (256 KiB flash, 64 KiB RAM), so that the link proves the firmware fits. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 256K
  RAM   : ORIGIN = 0x20000000, LENGTH = 64K
}

/* Never run: only linked. Generous sizes, so that the link checks nothing but the symbols. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   : ORIGIN = 0x20000000, LENGTH = 4M
}

/* QEMU's mps2-an386 (ARM MPS2 with the AN386 FPGA image, Cortex-M4F), as `info mtree`
   shows it: ZBT SSRAM1 (4 MiB at 0x0) holds the code, as flash would; ZBT SSRAM2/3
   (4 MiB at 0x20000000) is the data RAM. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   : ORIGIN = 0x20000000, LENGTH = 4M
}

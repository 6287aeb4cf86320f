/* ARM MPS2 with the AN386 FPGA image (Cortex-M4F), as QEMU's mps2-an386 models it: ZBT SSRAM1 (4 MiB) at
 * 0x00000000 holds code and the vector table, SSRAM2/3 (4 MiB) at 0x20000000 data and stack.
 * The controller needs far less; the limits below are the board's. */
MEMORY
{
    FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
    RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}
FW_STACK_SIZE = 16K;
INCLUDE sections.ld

/* A small Cortex-M0+ part for the compile-and-size build (no FPU): 256 KiB flash, 32 KiB SRAM, the memory of
 * e.g. an ATSAMD21G18. Nothing runs from this image; the link checks that the fixed-point controllers, the
 * runtime and the loop driver fit, and gives the figures of the size report. */
MEMORY
{
    FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 256K
    RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 32K
}
FW_STACK_SIZE = 4K;
INCLUDE sections.ld

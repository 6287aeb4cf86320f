/* Sections shared by every crmgen firmware image. The including script defines MEMORY {FLASH, RAM} and
 * FW_STACK_SIZE. Static memory only: there is no heap section, and anything that calls malloc fails to link. */
ENTRY(fw_reset_handler)

SECTIONS
{
    .text :
    {
        KEEP(*(.isr_vector))
        *(.text .text.*)
        *(.rodata .rodata.*)
        . = ALIGN(4);
    } > FLASH

    .ARM.exidx :
    {
        *(.ARM.exidx* .gnu.linkonce.armexidx.*)
    } > FLASH

    . = ALIGN(4);
    __data_load = .;
    .data : AT(__data_load)
    {
        __data_start = .;
        *(.data .data.*)
        . = ALIGN(4);
        __data_end = .;
    } > RAM

    .bss (NOLOAD) :
    {
        __bss_start = .;
        *(.bss .bss.* COMMON)
        . = ALIGN(4);
        __bss_end = .;
    } > RAM

    /* The stack is a region of its own, so that the link fails if data and stack do not fit together. */
    .stack (NOLOAD) : ALIGN(8)
    {
        __stack_bottom = .;
        . = . + FW_STACK_SIZE;
        . = ALIGN(8);
        __stack_top = .;
    } > RAM

    /DISCARD/ : { *(.ARM.attributes.discard) }
}

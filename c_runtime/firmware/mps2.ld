/* mps2.ld - linker script for the QEMU boards mps2-an386 (Cortex-M4) and mps2-an500 (Cortex-M7)
 * (hand-written). Both map 4 MiB of ZBT SSRAM at 0x00000000 (used here as "flash": the image is
 * loaded there, the vector table at 0 is where the core fetches its reset vector) and 4 MiB at
 * 0x20000000 (RAM: .data, .bss, the stack at the top). Sizes of the real boards' memories.
 */
ENTRY(am_reset_handler)

MEMORY
{
    FLASH (rx) : ORIGIN = 0x00000000, LENGTH = 4M
    RAM (rwx)  : ORIGIN = 0x20000000, LENGTH = 4M
}

STACK_SIZE = 0x4000; /* 16 KiB, far above the measured need; am_stack_paint() fills it */

SECTIONS
{
    .isr_vector : { KEEP(*(.isr_vector)) } > FLASH

    .text : {
        *(.text .text.*)
        *(.rodata .rodata.*)
        . = ALIGN(4);
    } > FLASH

    .ARM.exidx : { *(.ARM.exidx* .gnu.linkonce.armexidx.*) } > FLASH

    _sidata = LOADADDR(.data);
    .data : {
        . = ALIGN(4);
        _sdata = .;
        *(.data .data.*)
        . = ALIGN(4);
        _edata = .;
    } > RAM AT > FLASH

    .bss (NOLOAD) : {
        . = ALIGN(4);
        _sbss = .;
        *(.bss .bss.* COMMON)
        . = ALIGN(4);
        _ebss = .;
    } > RAM

    .heap (NOLOAD) : {
        . = ALIGN(8);
        end = .;        /* newlib's sbrk would start here; the firmware never allocates */
        _end = .;
    } > RAM

    .stack (NOLOAD) : {
        . = ALIGN(8);
        _sstack = .;
        . = . + STACK_SIZE;
        . = ALIGN(8);
        _estack = .;
    } > RAM
}

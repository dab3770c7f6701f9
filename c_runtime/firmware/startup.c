/* startup.c - minimal Cortex-M startup for the QEMU boards mps2-an386 (Cortex-M4) and
 * mps2-an500 (Cortex-M7) (hand-written).
 *
 * The vector table holds the initial stack pointer and the reset handler; every other exception
 * stops in am_fault_handler (semihosting exit with status 3, so a fault in the emulator is a
 * failed run, never a hang). Reset: enable the FPU (CPACR, full access to CP10/CP11), copy .data
 * from flash, zero .bss, call main() and exit with its return value through semihosting.
 * Symbols from the linker script mps2.ld: _estack, _sidata, _sdata, _edata, _sbss, _ebss.
 */
#include <stdint.h>

#include "am_semihost.h"

extern uint32_t _estack, _sidata[], _sdata[], _edata[], _sbss[], _ebss[];
int main(void);

void am_reset_handler(void);
void am_fault_handler(void);

void am_fault_handler(void)
{
    am_semihost_exit(3);
}

void am_reset_handler(void)
{
    volatile uint32_t *const cpacr = (volatile uint32_t *)0xE000ED88u;
    /* sizes in words from the addresses (the linker symbols are distinct objects to C) */
    const uintptr_t data_words = ((uintptr_t)_edata - (uintptr_t)_sdata) / 4u;
    const uintptr_t bss_words = ((uintptr_t)_ebss - (uintptr_t)_sbss) / 4u;
    uintptr_t i;
    *cpacr |= 0xFu << 20; /* CP10, CP11: full access (the FPU) */
    __asm__ volatile("dsb\n\tisb" ::: "memory");
    for (i = 0; i < data_words; ++i) {
        _sdata[i] = _sidata[i];
    }
    for (i = 0; i < bss_words; ++i) {
        _sbss[i] = 0u;
    }
    am_semihost_exit(main());
}

typedef void (*am_vector)(void);

/* Initial SP, reset, then NMI .. SysTick (14 system exceptions); no device interrupts are used. */
__attribute__((section(".isr_vector"), used)) static const am_vector vectors[16] = {
    (am_vector)(uintptr_t)&_estack, am_reset_handler, am_fault_handler, am_fault_handler,
    am_fault_handler, am_fault_handler, am_fault_handler, 0, 0, 0, 0, am_fault_handler,
    am_fault_handler, 0, am_fault_handler, am_fault_handler};

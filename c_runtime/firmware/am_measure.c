/* am_measure.c - see am_measure.h (hand-written). */
#include "am_measure.h"

#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)
#define STACK_PATTERN 0xA5C3E1F0u

extern uint32_t _sstack;
static uint32_t *painted_top; /* the SP when the stack was painted */

void am_measure_start(void)
{
    SYST_CSR = 0u;
    SYST_RVR = 0x00FFFFFFu;
    SYST_CVR = 0u;
    SYST_CSR = 5u; /* enable, processor clock, no interrupt */
}

uint32_t am_measure_ticks(void)
{
    return (0x00FFFFFFu - SYST_CVR) & 0x00FFFFFFu; /* counts down */
}

uint32_t am_measure_elapsed(uint32_t since)
{
    return (am_measure_ticks() - since) & 0x00FFFFFFu;
}

uint32_t am_measure_calibrate(uint32_t iterations)
{
    uint32_t start = am_measure_ticks(), n = iterations;
    __asm__ volatile("1:\n\tsubs %0, %0, #1\n\tbne 1b" : "+r"(n) : : "cc");
    return am_measure_elapsed(start);
}

void am_stack_paint(void)
{
    uint32_t *p = &_sstack, *sp;
    __asm__ volatile("mov %0, sp" : "=r"(sp));
    sp -= 16; /* leave this frame alone */
    while (p < sp) {
        *p++ = STACK_PATTERN;
    }
    painted_top = sp;
}

uint32_t am_stack_used(uintptr_t sp)
{
    const uint32_t *p = &_sstack;
    while (p < painted_top && *p == STACK_PATTERN) {
        ++p;
    }
    return (uint32_t)(sp - (uintptr_t)p);
}

/* am_measure.h - instruction counting and stack high-water marks on the emulated board
 * (hand-written).
 *
 * Instructions: SysTick (the 24-bit down-counter of every Cortex-M) on the processor clock.
 * QEMU run with `-icount shift=0` advances its virtual clock by exactly 1 ns per executed guest
 * instruction, and SysTick counts that clock (25 MHz on both mps2 boards: one tick per 40
 * instructions). am_measure_calibrate() measures the instructions per tick with a loop of known
 * length, so results are in instructions; one reading has a resolution of one tick.
 * Stack: am_stack_paint() fills the unused stack below the current SP with a pattern,
 * am_stack_used(sp) returns how many bytes below sp were overwritten since (the high-water mark of
 * the calls made in between, libm included; the painting leaves 64 bytes below its own frame alone).
 */
#ifndef AM_MEASURE_H
#define AM_MEASURE_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

void am_measure_start(void);              /* enable SysTick, free running */
uint32_t am_measure_ticks(void);          /* ticks elapsed since am_measure_start (mod 2^24) */
uint32_t am_measure_elapsed(uint32_t since); /* ticks from `since` to now (one wrap at most) */
/* Ticks taken by `iterations` iterations of a 2-instruction loop (subs, bne): the caller
 * divides to get instructions per tick. */
uint32_t am_measure_calibrate(uint32_t iterations);

/* The current stack pointer (of the calling frame). */
static inline uintptr_t am_stack_pointer(void)
{
    uintptr_t sp;
    __asm__ volatile("mov %0, sp" : "=r"(sp));
    return sp;
}

void am_stack_paint(void);
/* Bytes below `sp` (the caller's am_stack_pointer() before a call) written since the paint. */
uint32_t am_stack_used(uintptr_t sp);

#ifdef __cplusplus
}
#endif

#endif /* AM_MEASURE_H */

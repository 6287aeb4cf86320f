/* Board glue for the crmgen firmware images: reset, faults, stack high-water mark and the fixed-rate loop.
 *
 * The flight-code contract lives in the generated headers (<prefix>.h) and c_runtime/; this file is what a
 * firmware has to put around it: a periodic tick at the design rate, a place to sample sensors and apply
 * actuator commands, and overrun accounting. Static memory only; no dynamic allocation anywhere. */
#ifndef FW_H
#define FW_H

#include <stdint.h>

/* Core clock of the board: MPS2 AN386 runs its Cortex-M4 from the 25 MHz SYSCLK. */
#ifndef FW_CORE_HZ
#define FW_CORE_HZ 25000000u
#endif

/* Called on a fault or an unexpected exception with the exception number (3 = HardFault). Weak: the
 * default sleeps forever; PIL images override it to report and stop the emulator. Must not return. */
void fw_fault(uint32_t exception) __attribute__((noreturn));

/* Called with main()'s return value. Weak: the default sleeps forever. Must not return. */
void fw_main_returned(int status) __attribute__((noreturn));

/* Bytes of stack ever used since reset (the reset handler paints the stack). Cost: one pass over the
 * untouched part of the stack, so call it at the end of a run, not in the loop. */
uint32_t fw_stack_used_bytes(void);

/* Fixed-rate loop on SysTick from the core clock. */
typedef struct {
    uint32_t ticks;          /* periods started */
    uint32_t overruns;       /* periods whose work ran past the next tick */
    uint32_t busy_max_cycles; /* longest work of one period, core cycles (SysTick resolution) */
    uint32_t period_cycles;  /* length of one period, core cycles */
} fw_loop_stats_t;

/* Start SysTick at rate_hz. Returns 0, or -1 when core_hz / rate_hz is not a whole number of cycles
 * (the period would be approximate), is 0, or does not fit SysTick's 24 bits. Enables interrupts. */
int32_t fw_loop_start(uint32_t core_hz, uint32_t rate_hz);

/* End the work of the current period and sleep (WFI) until the next tick. When the work already ran past
 * the tick, returns at once and counts an overrun: the loop never tries to catch up by running twice. */
void fw_loop_wait(void);

/* Stop SysTick. */
void fw_loop_stop(void);

const fw_loop_stats_t *fw_loop_stats(void);

#endif /* FW_H */

/* Fixed-rate loop driver on the ARMv6-M/ARMv7-M SysTick timer (see fw.h).
 *
 * The tick interrupt only counts; all work runs in thread mode after fw_loop_wait() returns, so the
 * controller never runs inside an interrupt and its stack use adds to main()'s, not to an exception frame's. */
#include "fw.h"

#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)
#define SYST_CSR_ENABLE 0x1u
#define SYST_CSR_TICKINT 0x2u
#define SYST_CSR_CLKSOURCE 0x4u /* processor clock */

static volatile uint32_t fw_tick_count;
static uint32_t fw_tick_seen;
static fw_loop_stats_t fw_stats;

void fw_systick_handler(void);

void fw_systick_handler(void)
{
    fw_tick_count = fw_tick_count + 1u;
}

int32_t fw_loop_start(uint32_t core_hz, uint32_t rate_hz)
{
    uint32_t reload;
    /* The flight code is discretised for its period exactly: a rate SysTick can only approximate is refused. */
    if (rate_hz == 0u || core_hz / rate_hz == 0u || core_hz / rate_hz > 0x1000000u || core_hz % rate_hz != 0u) {
        return -1;
    }
    reload = core_hz / rate_hz - 1u;
    fw_stats.ticks = 0u;
    fw_stats.overruns = 0u;
    fw_stats.busy_max_cycles = 0u;
    fw_stats.period_cycles = reload + 1u;
    SYST_CSR = 0u;
    SYST_RVR = reload;
    SYST_CVR = 0u;
    fw_tick_seen = fw_tick_count;
    SYST_CSR = SYST_CSR_ENABLE | SYST_CSR_TICKINT | SYST_CSR_CLKSOURCE;
    __asm__ volatile("cpsie i" ::: "memory");
    return 0;
}

/* Sleep until the tick count moves past `seen`. Interrupts are masked around the test so that a tick that
 * arrives between the test and the WFI still wakes the core (WFI wakes on a pending interrupt even when
 * PRIMASK masks it); the handler then runs at the CPSIE. */
static void fw_sleep_past(uint32_t seen)
{
    for (;;) {
        __asm__ volatile("cpsid i" ::: "memory");
        if (fw_tick_count != seen) {
            __asm__ volatile("cpsie i" ::: "memory");
            return;
        }
        __asm__ volatile("wfi");
        __asm__ volatile("cpsie i" ::: "memory");
    }
}

void fw_loop_wait(void)
{
    uint32_t now = fw_tick_count;
    if (fw_stats.ticks == 0u) {
        fw_sleep_past(now); /* align the first period with a tick */
    } else if (now != fw_tick_seen) {
        /* The work of this period ran into the next one: start the next period now, count the overrun. */
        uint32_t late_cycles = fw_stats.period_cycles * (now - fw_tick_seen);
        fw_stats.overruns += 1u;
        if (late_cycles > fw_stats.busy_max_cycles) {
            fw_stats.busy_max_cycles = late_cycles; /* a lower bound: SysTick saw only whole periods */
        }
    } else {
        uint32_t busy = fw_stats.period_cycles - 1u - SYST_CVR; /* SysTick counts down from the reload */
        if (busy > fw_stats.busy_max_cycles) {
            fw_stats.busy_max_cycles = busy;
        }
        fw_sleep_past(now);
    }
    fw_tick_seen = fw_tick_count;
    fw_stats.ticks += 1u;
}

void fw_loop_stop(void)
{
    SYST_CSR = 0u;
}

const fw_loop_stats_t *fw_loop_stats(void)
{
    return &fw_stats;
}

/* Reset and exception entry for ARMv6-M and ARMv7E-M (Cortex-M0+, Cortex-M4F).
 *
 * The reset handler copies .data, clears .bss, paints the stack (so a run can report its high-water mark),
 * enables the FPU when the image is built for one, and calls main(). Faults and unexpected interrupts go to
 * fw_fault(), which an application may override (semihost.c does for the PIL images: it reports the fault
 * and stops the emulator). */
#include "fw.h"

#include <stdint.h>

extern uint32_t __data_load[], __data_start[], __data_end[];
extern uint32_t __bss_start[], __bss_end[];
extern uint32_t __stack_bottom[], __stack_top[];

int main(void);

void fw_reset_handler(void) __attribute__((noreturn));
void fw_default_handler(void);
void fw_systick_handler(void);

__attribute__((weak, noreturn)) void fw_fault(uint32_t exception)
{
    (void)exception;
    for (;;) {
        __asm__ volatile("wfi");
    }
}

__attribute__((weak, noreturn)) void fw_main_returned(int status)
{
    (void)status;
    for (;;) {
        __asm__ volatile("wfi");
    }
}

void fw_default_handler(void)
{
    uint32_t ipsr;
    __asm__ volatile("mrs %0, ipsr" : "=r"(ipsr));
    fw_fault(ipsr & 0x1FFu);
}

/* Weak so that a firmware without a tick (the selftest) still links; fw_loop.c provides the real one. */
__attribute__((weak, alias("fw_default_handler"))) void fw_systick_handler(void);

typedef void (*fw_vector_t)(void);

/* The first 16 entries are the architecture's; external interrupts are not used and fall to the default. */
__attribute__((section(".isr_vector"), used)) static const fw_vector_t fw_vectors[16 + 8] = {
    (fw_vector_t)(uintptr_t)__stack_top, /* MISRA C:2012 Rule 11.1 deviation: the initial SP is data */
    fw_reset_handler,
    fw_default_handler, /* NMI */
    fw_default_handler, /* HardFault */
    fw_default_handler, /* MemManage */
    fw_default_handler, /* BusFault */
    fw_default_handler, /* UsageFault */
    0, 0, 0, 0,
    fw_default_handler, /* SVCall */
    fw_default_handler, /* DebugMonitor */
    0,
    fw_default_handler, /* PendSV */
    fw_systick_handler,
    fw_default_handler, fw_default_handler, fw_default_handler, fw_default_handler,
    fw_default_handler, fw_default_handler, fw_default_handler, fw_default_handler,
};

#define FW_STACK_PAINT 0xC0FFEE5Au

/* Linker symbols are distinct objects to C: comparing pointers to two of them is undefined, so the loops
 * below count words from their addresses instead (MISRA C:2012 Rule 11.4 deviation: pointer to integer). */
static uint32_t fw_words_between(const uint32_t *lo, const uint32_t *hi)
{
    return (uint32_t)(((uintptr_t)hi - (uintptr_t)lo) / sizeof(uint32_t));
}

void fw_reset_handler(void)
{
    uint32_t i, n;
    uintptr_t sp;

    n = fw_words_between(__data_start, __data_end);
    for (i = 0u; i < n; ++i) {
        __data_start[i] = __data_load[i];
    }
    n = fw_words_between(__bss_start, __bss_end);
    for (i = 0u; i < n; ++i) {
        __bss_start[i] = 0u;
    }
    /* Paint the stack below what this function uses (64 bytes of margin). */
    __asm__ volatile("mov %0, sp" : "=r"(sp));
    n = (sp > (uintptr_t)__stack_bottom + 64u) ? (uint32_t)((sp - 64u - (uintptr_t)__stack_bottom) / sizeof(uint32_t))
                                                : 0u;
    for (i = 0u; i < n; ++i) {
        __stack_bottom[i] = FW_STACK_PAINT;
    }
#if defined(__ARM_FP)
    /* CPACR: full access to CP10 and CP11 (the FPU) before the first floating-point instruction. */
    *(volatile uint32_t *)0xE000ED88u |= (0xFu << 20);
    __asm__ volatile("dsb\n\tisb" ::: "memory");
#endif
    fw_main_returned(main());
}

uint32_t fw_stack_used_bytes(void)
{
    uint32_t n = fw_words_between(__stack_bottom, __stack_top);
    uint32_t i = 0u;
    while (i < n && __stack_bottom[i] == FW_STACK_PAINT) {
        ++i;
    }
    return (n - i) * (uint32_t)sizeof(uint32_t);
}

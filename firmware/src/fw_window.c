#include "fw_window.h"

/* The asm keeps the calls from being merged or removed; noinline keeps the symbols. */
__attribute__((noinline)) void fw_window_open(void)
{
    __asm__ volatile("" ::: "memory");
}

__attribute__((noinline)) void fw_window_close(void)
{
    __asm__ volatile("" ::: "memory");
}

__attribute__((noinline)) void fw_window_calibrate(void)
{
    fw_window_open();
    fw_window_close();
    /* Keeps close() a call, as in a real window, rather than a tail jump, which would count one more. */
    __asm__ volatile("" ::: "memory");
}

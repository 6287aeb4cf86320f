/* Minimal ARM semihosting client for bare-metal Cortex-M (ARM "Semihosting for AArch32 and AArch64", v2.0).
 *
 * Every call traps with BKPT 0xAB; a debugger or an emulator (qemu-system-arm -semihosting) services it.
 * On a board without a debugger attached the BKPT escalates to HardFault, so these calls belong in the PIL and
 * test images only, never in a flight image. No heap, no locale, no stdio: a few hundred bytes of text.
 *
 * Cost: one trap per call; the host does the I/O while the target is halted (zero target cycles under QEMU).
 * Failure: every function returns a negative value on failure; none of them blocks forever on its own. */
#ifndef FW_SEMIHOST_H
#define FW_SEMIHOST_H

#include <stddef.h>
#include <stdint.h>

/* Open modes of SYS_OPEN (index into fopen's "r","rb","r+","r+b","w","wb",...). */
#define SH_MODE_RB 1
#define SH_MODE_WB 5

/* Write a NUL-terminated string to the host's debug console. */
void sh_write0(const char *s);

/* Open a host file; returns a handle >= 0, or -1. */
int32_t sh_open(const char *path, int32_t mode);

/* Read up to len bytes; returns the number of bytes read (0 at end of file), or -1 on error. */
int32_t sh_read(int32_t fd, void *buf, size_t len);

/* Write len bytes; returns 0 when all were written, or -1. */
int32_t sh_write(int32_t fd, const void *buf, size_t len);

int32_t sh_close(int32_t fd);

/* Copy the command line the host passes (QEMU: -semihosting-config arg=...) into buf, NUL-terminated.
 * Returns its length, or -1 if the host has none or it does not fit. */
int32_t sh_get_cmdline(char *buf, size_t len);

/* Stop the target and hand status to the host as the emulator's exit status (SYS_EXIT_EXTENDED). */
void sh_exit(int32_t status) __attribute__((noreturn));

/* The name an image linking this client reports itself by ("pil", "selftest"): each image's main file
 * defines it. With it, semihost.c overrides startup.c's weak fw_fault() (prints "<tag>: fault, exception N"
 * and exits with 128 + N) and fw_main_returned() (exits with main()'s status). */
extern const char fw_image_tag[];

#endif /* FW_SEMIHOST_H */

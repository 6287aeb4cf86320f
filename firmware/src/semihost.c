/* Minimal ARM semihosting client: see semihost.h for the contract. */
#include "semihost.h"

#include "fw.h"
#include "fw_text.h"

#include <string.h>

/* Operation numbers from the semihosting specification. */
enum {
    SYS_OPEN = 0x01,
    SYS_CLOSE = 0x02,
    SYS_WRITE0 = 0x04,
    SYS_WRITE = 0x05,
    SYS_READ = 0x06,
    SYS_GET_CMDLINE = 0x15,
    SYS_EXIT = 0x18,
    SYS_EXIT_EXTENDED = 0x20
};

#define ADP_STOPPED_APPLICATION_EXIT 0x20026u

/* The trap: r0 = operation, r1 = argument (usually a pointer to a parameter block); the result comes back in
 * r0. "memory" clobber: the host reads and writes the blocks r1 points to. */
static int32_t sh_call(uint32_t op, const void *arg)
{
    register uint32_t r0 __asm__("r0") = op;
    register const void *r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
    return (int32_t)r0;
}

void sh_write0(const char *s)
{
    (void)sh_call(SYS_WRITE0, s);
}

int32_t sh_open(const char *path, int32_t mode)
{
    uint32_t block[3];
    block[0] = (uint32_t)(uintptr_t)path;
    block[1] = (uint32_t)mode;
    block[2] = (uint32_t)strlen(path);
    return sh_call(SYS_OPEN, block);
}

int32_t sh_read(int32_t fd, void *buf, size_t len)
{
    uint32_t block[3];
    int32_t left;
    block[0] = (uint32_t)fd;
    block[1] = (uint32_t)(uintptr_t)buf;
    block[2] = (uint32_t)len;
    left = sh_call(SYS_READ, block); /* the host returns the number of bytes NOT read */
    if (left < 0 || (uint32_t)left > len) {
        return -1;
    }
    return (int32_t)(len - (uint32_t)left);
}

int32_t sh_write(int32_t fd, const void *buf, size_t len)
{
    uint32_t block[3];
    block[0] = (uint32_t)fd;
    block[1] = (uint32_t)(uintptr_t)buf;
    block[2] = (uint32_t)len;
    return (sh_call(SYS_WRITE, block) == 0) ? 0 : -1;
}

int32_t sh_close(int32_t fd)
{
    uint32_t block[1];
    block[0] = (uint32_t)fd;
    return sh_call(SYS_CLOSE, block);
}

int32_t sh_get_cmdline(char *buf, size_t len)
{
    uint32_t block[2];
    block[0] = (uint32_t)(uintptr_t)buf;
    block[1] = (uint32_t)len;
    if (sh_call(SYS_GET_CMDLINE, block) != 0) {
        return -1;
    }
    return (int32_t)block[1]; /* the host writes back the length it used */
}

void sh_exit(int32_t status)
{
    uint32_t block[2];
    block[0] = ADP_STOPPED_APPLICATION_EXIT;
    block[1] = (uint32_t)status;
    (void)sh_call(SYS_EXIT_EXTENDED, block);
    /* A host without SYS_EXIT_EXTENDED: plain SYS_EXIT reports only success or failure. */
    (void)sh_call(SYS_EXIT, (const void *)(uintptr_t)((status == 0) ? ADP_STOPPED_APPLICATION_EXIT : 0x20023u));
    for (;;) {
        __asm__ volatile("bkpt 0x00");
    }
}

void fw_fault(uint32_t exception)
{
    char line[64];
    fw_text_t t;
    fw_text_init(&t, line, sizeof line);
    fw_text_str(&t, fw_image_tag);
    fw_text_str(&t, ": fault, exception ");
    fw_text_u32(&t, exception);
    fw_text_str(&t, "\n");
    sh_write0(line);
    sh_exit((int32_t)(128u + exception));
}

void fw_main_returned(int status)
{
    sh_exit((int32_t)status);
}

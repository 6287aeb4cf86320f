/* Board bring-up check for the PIL infrastructure, independent of any controller: boots, reads a host file
 * through semihosting, writes its CRC-32 (the IEEE polynomial of zlib.crc32) back to a host file, runs a few
 * periods of the fixed-rate loop, prints a summary and exits with a status computed from the data, so a
 * test can check every link of the chain against an answer computed on the host.
 *
 * It also brackets exactly 100 NOPs with an instruction-count window (after an empty calibration window),
 * so a test can check the QEMU plugin's count: the difference of the two windows must be 100.
 *
 * Command line (semihosting): selftest IN OUT [fault|overrun]. With "fault" it then executes an undefined
 * instruction, which must come back as exit status 128 + 3 (HardFault) through fw_fault(). With "overrun"
 * the work of period 10 takes several periods (a busy loop of 400000 iterations), which the loop must count
 * as one overrun without running the missed periods. */
#include "fw.h"
#include "fw_text.h"
#include "fw_window.h"
#include "semihost.h"

#include <stdint.h>
#include <string.h>

#define SELFTEST_TICKS 40u
#define SELFTEST_RATE_HZ 400u

static uint32_t crc32_update(uint32_t crc, const uint8_t *p, size_t n)
{
    size_t i;
    int bit;
    for (i = 0u; i < n; ++i) {
        crc ^= p[i];
        for (bit = 0; bit < 8; ++bit) {
            crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
        }
    }
    return crc;
}

static void say(const char *a, const char *b)
{
    char line[160];
    fw_text_t t;
    fw_text_init(&t, line, sizeof line);
    fw_text_str(&t, a);
    fw_text_str(&t, b);
    fw_text_str(&t, "\n");
    sh_write0(line);
}

/* fw_fault and fw_main_returned: semihost.c, under this tag. */
const char fw_image_tag[] = "selftest";

int main(void)
{
    static char cmdline[256];
    static uint8_t chunk[512];
    char *argv[4];
    size_t argc;
    int32_t fd;
    int32_t got;
    uint32_t crc = 0xFFFFFFFFu;
    uint32_t bytes = 0u;
    uint32_t result[2];
    uint32_t i;
    char line[160];
    fw_text_t t;

    if (sh_get_cmdline(cmdline, sizeof cmdline) < 0) {
        say("selftest: no semihosting command line", "");
        return 2;
    }
    argc = fw_split_words(cmdline, argv, 4u);
    if (argc < 3u) {
        say("selftest: usage: selftest IN OUT [fault]", "");
        return 2;
    }
    fd = sh_open(argv[1], SH_MODE_RB);
    if (fd < 0) {
        say("selftest: cannot open ", argv[1]);
        return 2;
    }
    do {
        got = sh_read(fd, chunk, sizeof chunk);
        if (got < 0) {
            say("selftest: read error on ", argv[1]);
            return 2;
        }
        crc = crc32_update(crc, chunk, (size_t)got);
        bytes += (uint32_t)got;
    } while (got > 0);
    (void)sh_close(fd);
    crc ^= 0xFFFFFFFFu;

    result[0] = crc;
    result[1] = bytes;
    fd = sh_open(argv[2], SH_MODE_WB);
    if (fd < 0 || sh_write(fd, result, sizeof result) != 0 || sh_close(fd) != 0) {
        say("selftest: cannot write ", argv[2]);
        return 2;
    }

    fw_window_calibrate();
    fw_window_open();
    __asm__ volatile(".rept 100\n\tnop\n\t.endr" ::: "memory");
    fw_window_close();

    if (fw_loop_start(FW_CORE_HZ, SELFTEST_RATE_HZ) != 0) {
        say("selftest: SysTick cannot make the rate", "");
        return 2;
    }
    for (i = 0u; i < SELFTEST_TICKS; ++i) {
        fw_loop_wait();
        if (i == 10u && argc > 3u && strcmp(argv[3], "overrun") == 0) {
            volatile uint32_t spin;
            for (spin = 0u; spin < 400000u; spin = spin + 1u) {
            }
        }
    }
    fw_loop_stop();

    fw_text_init(&t, line, sizeof line);
    fw_text_str(&t, "selftest: bytes=");
    fw_text_u32(&t, bytes);
    fw_text_str(&t, " crc32=");
    fw_text_hex32(&t, crc);
    fw_text_str(&t, " ticks=");
    fw_text_u32(&t, fw_loop_stats()->ticks);
    fw_text_str(&t, " overruns=");
    fw_text_u32(&t, fw_loop_stats()->overruns);
    fw_text_str(&t, " stack_used=");
    fw_text_u32(&t, fw_stack_used_bytes());
    fw_text_str(&t, "\n");
    sh_write0(line);

    if (argc > 3u && strcmp(argv[3], "fault") == 0) {
        __asm__ volatile("udf #0");
    }
    return (int)(crc & 0x3Fu) + 1;
}

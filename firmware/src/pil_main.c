/* PIL image: the generated controllers in the fixed-rate loop, with sensors and actuators replaced by
 * host files through semihosting.
 *
 * Command line (semihosting): pil IN OUT. Each period: wait for the tick, read one input frame, step every
 * axis (pil_core.c), write one output frame. At the end it prints one summary line,
 *   pil: ticks=N overruns=K busy_max_cycles=B period_cycles=P stack_used=S
 * and exits with 0; 2 on a bad command line or file, 128 + exception number on a fault.
 * The first instruction-count window is the empty calibration window (fw_window_calibrate), then one
 * window per axis and period, in order. */
#include "fw.h"
#include "fw_text.h"
#include "fw_window.h"
#include "pil_core.h"
#include "semihost.h"

#include <stddef.h>
#include <stdint.h>

static void say(const char *a, const char *b)
{
    char line[200];
    fw_text_t t;
    fw_text_init(&t, line, sizeof line);
    fw_text_str(&t, "pil: ");
    fw_text_str(&t, a);
    fw_text_str(&t, b);
    fw_text_str(&t, "\n");
    sh_write0(line);
}

/* fw_fault and fw_main_returned: semihost.c, under this tag. */
const char fw_image_tag[] = "pil";

static int32_t read_exact(int32_t fd, void *buf, size_t len)
{
    unsigned char *p = (unsigned char *)buf;
    size_t done = 0u;
    while (done < len) {
        int32_t got = sh_read(fd, p + done, len - done);
        if (got <= 0) {
            return -1;
        }
        done += (size_t)got;
    }
    return 0;
}

static void say_summary(void)
{
    char line[200];
    fw_text_t t;
    const fw_loop_stats_t *st = fw_loop_stats();
    fw_text_init(&t, line, sizeof line);
    fw_text_str(&t, "pil: ticks=");
    fw_text_u32(&t, st->ticks);
    fw_text_str(&t, " overruns=");
    fw_text_u32(&t, st->overruns);
    fw_text_str(&t, " busy_max_cycles=");
    fw_text_u32(&t, st->busy_max_cycles);
    fw_text_str(&t, " period_cycles=");
    fw_text_u32(&t, st->period_cycles);
    fw_text_str(&t, " stack_used=");
    fw_text_u32(&t, fw_stack_used_bytes());
    fw_text_str(&t, "\n");
    sh_write0(line);
}

int main(void)
{
    static char cmdline[512];
    static uint32_t frame_in[PIL_MAX_FRAME_WORDS];
    static uint32_t frame_out[PIL_MAX_FRAME_WORDS];
    char *argv[3];
    pil_in_header_t hin;
    pil_out_header_t hout;
    int32_t fin, fout;
    uint32_t i;

    if (sh_get_cmdline(cmdline, sizeof cmdline) < 0 || fw_split_words(cmdline, argv, 3u) != 3u) {
        say("usage: pil IN OUT (semihosting command line)", "");
        return 2;
    }
    fin = sh_open(argv[1], SH_MODE_RB);
    if (fin < 0 || read_exact(fin, &hin, sizeof hin) != 0) {
        say("cannot read ", argv[1]);
        return 2;
    }
    if (hin.magic != PIL_MAGIC_IN || hin.format != PIL_FORMAT || hin.n_axes != pil_n_axes() ||
        hin.words_in != pil_words_in()) {
        say("input does not match this image's axes and frame layout: ", argv[1]);
        return 2;
    }
    fout = sh_open(argv[2], SH_MODE_WB);
    hout.magic = PIL_MAGIC_OUT;
    hout.format = PIL_FORMAT;
    hout.n_axes = pil_n_axes();
    hout.n_ticks = hin.n_ticks;
    hout.words_out = pil_words_out();
    if (fout < 0 || sh_write(fout, &hout, sizeof hout) != 0) {
        say("cannot write ", argv[2]);
        return 2;
    }
    for (i = 0u; i < pil_n_axes(); ++i) {
        uint32_t bytes = pil_state_bytes(i);
        if (sh_write(fout, &bytes, sizeof bytes) != 0) {
            say("cannot write ", argv[2]);
            return 2;
        }
    }

    pil_init();
    if (read_exact(fin, frame_in, 4u * (size_t)pil_trim_words()) != 0 || pil_set_trim(frame_in) != 0) {
        say("trim missing or refused by a controller: ", argv[1]);
        return 2;
    }
    fw_window_calibrate();
    if (fw_loop_start(FW_CORE_HZ, pil_rate_hz()) != 0) {
        say("SysTick cannot make the design rate", "");
        return 2;
    }
    for (i = 0u; i < hin.n_ticks; ++i) {
        fw_loop_wait();
        if (read_exact(fin, frame_in, 4u * (size_t)hin.words_in) != 0) {
            say("input ends early: ", argv[1]);
            return 2;
        }
        pil_tick(frame_in, frame_out);
        if (sh_write(fout, frame_out, 4u * (size_t)hout.words_out) != 0) {
            say("cannot write ", argv[2]);
            return 2;
        }
    }
    fw_loop_stop();
    (void)sh_close(fin);
    if (sh_close(fout) != 0) {
        say("cannot close ", argv[2]);
        return 2;
    }
    say_summary();
    return 0;
}

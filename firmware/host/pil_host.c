/* Host twin of the PIL image: the same pil_core.c and generated controllers, compiled with the host's gcc,
 * reading and writing the same files with stdio (no loop timing: the host run is the reference).
 *   pil_host IN OUT          exit status 0, or 2 with a message on stderr */
#include "fw_window.h"
#include "pil_core.h"

#include <stdio.h>
#include <stdlib.h>

/* The windows only mean something under the QEMU plugin. */
void fw_window_open(void) {}
void fw_window_close(void) {}
void fw_window_calibrate(void) {}

static FILE *fin, *fout;

/* Report, close what is open, and give the exit status. */
static int fail(const char *what, const char *path)
{
    fprintf(stderr, "pil_host: %s %s\n", what, path);
    if (fin != NULL) {
        fclose(fin);
    }
    if (fout != NULL) {
        fclose(fout);
    }
    return 2;
}

int main(int argc, char **argv)
{
    static uint32_t frame_in[PIL_MAX_FRAME_WORDS];
    static uint32_t frame_out[PIL_MAX_FRAME_WORDS];
    pil_in_header_t hin;
    pil_out_header_t hout;
    uint32_t i;

    if (argc != 3) {
        fprintf(stderr, "usage: pil_host IN OUT\n");
        return 2;
    }
    fin = fopen(argv[1], "rb");
    if (fin == NULL || fread(&hin, sizeof hin, 1, fin) != 1) {
        return fail("cannot read", argv[1]);
    }
    if (hin.magic != PIL_MAGIC_IN || hin.format != PIL_FORMAT || hin.n_axes != pil_n_axes() ||
        hin.words_in != pil_words_in()) {
        return fail("input does not match this build's axes and frame layout:", argv[1]);
    }
    fout = fopen(argv[2], "wb");
    hout.magic = PIL_MAGIC_OUT;
    hout.format = PIL_FORMAT;
    hout.n_axes = pil_n_axes();
    hout.n_ticks = hin.n_ticks;
    hout.words_out = pil_words_out();
    if (fout == NULL || fwrite(&hout, sizeof hout, 1, fout) != 1) {
        return fail("cannot write", argv[2]);
    }
    for (i = 0u; i < pil_n_axes(); ++i) {
        uint32_t bytes = pil_state_bytes(i);
        if (fwrite(&bytes, sizeof bytes, 1, fout) != 1) {
            return fail("cannot write", argv[2]);
        }
    }
    pil_init();
    if (fread(frame_in, 4u, pil_trim_words(), fin) != pil_trim_words() || pil_set_trim(frame_in) != 0) {
        return fail("trim missing or refused by a controller:", argv[1]);
    }
    for (i = 0u; i < hin.n_ticks; ++i) {
        if (fread(frame_in, 4u, hin.words_in, fin) != hin.words_in) {
            return fail("input ends early:", argv[1]);
        }
        pil_tick(frame_in, frame_out);
        if (fwrite(frame_out, 4u, hout.words_out, fout) != hout.words_out) {
            return fail("cannot write", argv[2]);
        }
    }
    fclose(fin);
    fin = NULL;
    if (fclose(fout) != 0) {
        fout = NULL;
        return fail("cannot close", argv[2]);
    }
    return 0;
}

/* Processor-in-the-loop core: the same code steps the generated controllers on the target (pil_main.c,
 * semihosting I/O, fixed-rate loop) and on the host (host/pil_host.c, stdio), so that the two runs differ
 * only in compiler and CPU.
 *
 * Files are little-endian 32-bit words.
 *   input:  pil_in_header_t, then the trim (pil_trim_words() words: per axis y_trim[NY], u_trim[NU]),
 *           then n_ticks frames of pil_words_in() words;
 *   output: pil_out_header_t, then n_axes words (sizeof of each axis state, for the reader's check),
 *           then n_ticks frames of pil_words_out() words.
 * An input frame holds, for each axis in manifest order: y[NY], z_cmd[NZ] (float32 bit patterns or raw
 * fixed-point integers, whichever the back-end takes), then one control word: bit 0 = adapt, bit 1 = call
 * <prefix>_reset_adaptation() before the step. An output frame holds, per axis: u[NU], status, and a
 * 32-bit FNV-1a hash of the axis state after the step (so that a difference inside the controller shows
 * at the step where it appears, not only when it reaches u). */
#ifndef PIL_CORE_H
#define PIL_CORE_H

#include <stdint.h>

#define PIL_MAGIC_IN 0x4E494C50u  /* "PLIN" */
#define PIL_MAGIC_OUT 0x54554F50u /* "POUT" */
#define PIL_FORMAT 1u

#define PIL_CTL_ADAPT 0x1u
#define PIL_CTL_RESET_ADAPTATION 0x2u

/* Frame layout of one axis, axes in the build's order (fw_axes.h):
 *   in:  y[NY], z_cmd[NZ], then PIL_IN_CTL_WORDS control word (PIL_CTL_* flags);
 *   out: u[NU], then PIL_OUT_TAIL_WORDS words: the status word and the FNV-1a hash of the axis' state.
 * The trim block before the frames holds y_trim[NY], u_trim[NU] of every axis. */
#define PIL_IN_CTL_WORDS 1u
#define PIL_OUT_TAIL_WORDS 2u

typedef struct {
    uint32_t magic;
    uint32_t format;
    uint32_t n_axes;
    uint32_t n_ticks;
    uint32_t words_in; /* per frame */
} pil_in_header_t;

typedef struct {
    uint32_t magic;
    uint32_t format;
    uint32_t n_axes;
    uint32_t n_ticks;
    uint32_t words_out; /* per frame */
} pil_out_header_t;

uint32_t pil_n_axes(void);
uint32_t pil_words_in(void);
uint32_t pil_words_out(void);
uint32_t pil_rate_hz(void);

/* sizeof of the state of axis i (i < pil_n_axes()). */
uint32_t pil_state_bytes(uint32_t i);

uint32_t pil_trim_words(void);

/* Initialise every controller (<prefix>_init). */
void pil_init(void);

/* Set the trim of every axis from pil_trim_words() words (<prefix>_set_trim). Returns CRM_OK, or the error
 * code (CRM_ERR_* of crm_runtime.h) of the first axis that refuses its trim; every other axis is still set.
 * Call after pil_init(). */
int32_t pil_set_trim(const uint32_t *words);

/* One period: for each axis, unpack in[], step it inside an instruction-count window (fw_window.h) and
 * pack out[]. in has pil_words_in() words, out pil_words_out(). */
void pil_tick(const uint32_t *in, uint32_t *out);

/* Largest frame of any build, for static buffers. */
#define PIL_MAX_FRAME_WORDS 256u

#endif /* PIL_CORE_H */

/* PIL core: see pil_core.h. The axis list comes from fw_axes.h, written from codegen's manifest.json by
 * firmware/tools/fw_axes.py as FW_AXES(X) X(prefix, PREFIX) ... */
#include "pil_core.h"

#include "fw_axes.h"
#include "fw_window.h"

#include <stddef.h>
#include <string.h>

static uint32_t pil_fnv1a(const void *p, size_t n)
{
    const unsigned char *b = (const unsigned char *)p;
    uint32_t h = 2166136261u;
    size_t i;
    for (i = 0u; i < n; ++i) {
        h ^= (uint32_t)b[i];
        h *= 16777619u;
    }
    return h;
}

/* Per axis: the state, and the words of its input and output frames. Every signal is one 32-bit word on
 * both back-ends, checked at compile time (C99 has no static assert: a negative array size stops it). */
#define PIL_AXIS_STATE(p, P) \
    static p##_t p##_state; \
    typedef char p##_y_is_words[(sizeof(((p##_in_t *)0)->y) == 4u * (P##_NY)) ? 1 : -1]; \
    typedef char p##_z_is_words[(sizeof(((p##_in_t *)0)->z_cmd) == 4u * (P##_NZ)) ? 1 : -1]; \
    typedef char p##_u_is_words[(sizeof(((p##_out_t *)0)->u) == 4u * (P##_NU)) ? 1 : -1];
FW_AXES(PIL_AXIS_STATE)

#define PIL_AXIS_WORDS_IN(p, P) + (P##_NY) + (P##_NZ) + PIL_IN_CTL_WORDS
#define PIL_AXIS_WORDS_OUT(p, P) + (P##_NU) + PIL_OUT_TAIL_WORDS
#define PIL_AXIS_ONE(p, P) + 1u
#define PIL_AXIS_TRIM_WORDS(p, P) + (P##_NY) + (P##_NU)

#define PIL_WORDS_IN (0u FW_AXES(PIL_AXIS_WORDS_IN))
#define PIL_WORDS_OUT (0u FW_AXES(PIL_AXIS_WORDS_OUT))
#define PIL_N_AXES (0u FW_AXES(PIL_AXIS_ONE))
#define PIL_TRIM_WORDS (0u FW_AXES(PIL_AXIS_TRIM_WORDS))

typedef char pil_frames_fit[(PIL_WORDS_IN <= PIL_MAX_FRAME_WORDS && PIL_WORDS_OUT <= PIL_MAX_FRAME_WORDS &&
                             PIL_TRIM_WORDS <= PIL_MAX_FRAME_WORDS) ? 1 : -1];

uint32_t pil_n_axes(void)
{
    return PIL_N_AXES;
}

uint32_t pil_words_in(void)
{
    return PIL_WORDS_IN;
}

uint32_t pil_words_out(void)
{
    return PIL_WORDS_OUT;
}

uint32_t pil_trim_words(void)
{
    return PIL_TRIM_WORDS;
}

uint32_t pil_rate_hz(void)
{
    return FW_RATE_HZ;
}

uint32_t pil_state_bytes(uint32_t i)
{
    static const uint32_t bytes[] = {
#define PIL_AXIS_BYTES(p, P) (uint32_t)sizeof(p##_t),
        FW_AXES(PIL_AXIS_BYTES)
#undef PIL_AXIS_BYTES
    };
    return (i < PIL_N_AXES) ? bytes[i] : 0u;
}

void pil_init(void)
{
#define PIL_AXIS_INIT(p, P) p##_init(&p##_state);
    FW_AXES(PIL_AXIS_INIT)
#undef PIL_AXIS_INIT
}

int32_t pil_set_trim(const uint32_t *words)
{
    const uint32_t *src = words;
    int32_t rc = CRM_OK;
#define PIL_AXIS_TRIM(p, P) \
    { \
        p##_real_t p##_y_trim[P##_NY]; \
        p##_real_t p##_u_trim[P##_NU]; \
        memcpy(p##_y_trim, src, sizeof p##_y_trim); \
        src += (P##_NY); \
        memcpy(p##_u_trim, src, sizeof p##_u_trim); \
        src += (P##_NU); \
        { \
            const int32_t p##_rc = p##_set_trim(&p##_state, p##_y_trim, p##_u_trim); \
            if ((p##_rc != CRM_OK) && (rc == CRM_OK)) { \
                rc = p##_rc; \
            } \
        } \
    }
    FW_AXES(PIL_AXIS_TRIM)
#undef PIL_AXIS_TRIM
    return rc;
}

void pil_tick(const uint32_t *in, uint32_t *out)
{
    const uint32_t *src = in;
    uint32_t *dst = out;
#define PIL_AXIS_TICK(p, P) \
    { \
        p##_in_t p##_in; \
        p##_out_t p##_out; \
        uint32_t p##_ctl; \
        memcpy(p##_in.y, src, sizeof p##_in.y); \
        src += (P##_NY); \
        memcpy(p##_in.z_cmd, src, sizeof p##_in.z_cmd); \
        src += (P##_NZ); \
        p##_ctl = *src; \
        src += PIL_IN_CTL_WORDS; \
        p##_in.adapt = (p##_ctl & PIL_CTL_ADAPT) != 0u; \
        if ((p##_ctl & PIL_CTL_RESET_ADAPTATION) != 0u) { \
            p##_reset_adaptation(&p##_state); \
        } \
        fw_window_open(); \
        p##_step(&p##_state, &p##_in, &p##_out); \
        fw_window_close(); \
        memcpy(dst, p##_out.u, sizeof p##_out.u); \
        dst += (P##_NU); \
        dst[0] = (uint32_t)p##_out.status; \
        dst[1] = pil_fnv1a(&p##_state, sizeof p##_state); \
        dst += PIL_OUT_TAIL_WORDS; \
    }
    FW_AXES(PIL_AXIS_TICK)
#undef PIL_AXIS_TICK
}

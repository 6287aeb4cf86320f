/* Shared checks of the crmgen fuzz harnesses (verify/fuzz/*.c): a violated invariant aborts, which libFuzzer
 * reports as a crash with the input that caused it. fuzz_limits.h is rendered per build by verify/fuzz.py
 * from the codegen manifest (surface limits, rate steps, declared ranges, Theta bound). */
#ifndef CRMGEN_FUZZ_COMMON_H
#define CRMGEN_FUZZ_COMMON_H

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define FZ_CHECK(cond, ...)                                                       \
    do {                                                                          \
        if (!(cond)) {                                                            \
            fprintf(stderr, "fuzz invariant violated: %s (%s:%d): ", #cond,       \
                    __FILE__, __LINE__);                                          \
            fprintf(stderr, __VA_ARGS__);                                         \
            fprintf(stderr, "\n");                                                \
            abort();                                                              \
        }                                                                         \
    } while (0)

/* A byte reader over the fuzzer's input: reads past the end return zeros, so every input is a valid run. */
typedef struct {
    const uint8_t *p;
    size_t n;
    size_t k;
} fz_reader_t;

static inline uint8_t fz_u8(fz_reader_t *r)
{
    return (r->k < r->n) ? r->p[r->k++] : 0u;
}

static inline uint32_t fz_u32(fz_reader_t *r)
{
    uint32_t v = 0u;
    for (unsigned i = 0u; i < 4u; ++i) {
        v |= (uint32_t)fz_u8(r) << (8u * i);
    }
    return v;
}

static inline int fz_more(const fz_reader_t *r)
{
    return r->k < r->n;
}

/* Any float bit pattern, NaN and Inf included. */
static inline float fz_f32(fz_reader_t *r)
{
    uint32_t b = fz_u32(r);
    float f;
    memcpy(&f, &b, sizeof f);
    return f;
}

#endif

/* crm_runtime: out-of-line helpers (see crm_runtime.h for the contracts). */
#include "crm_runtime.h"

#include <string.h>

float crm_proj_scale_f(float sumsq, float bound)
{
    /* First guess of 1/sqrt(sumsq) from the exponent (relative error < 3.5 %), then Newton steps
     * r <- r (1.5 - 0.5 x r^2), each squaring the relative error. memcpy is the C99-defined type pun. */
    uint32_t bits;
    float r;
    float half = 0.5f * sumsq;
    unsigned k;
    memcpy(&bits, &sumsq, sizeof bits);
    bits = 0x5f3759dfu - (bits >> 1);
    memcpy(&r, &bits, sizeof r);
    for (k = 0u; k < 4u; ++k) {
        r = r * (1.5f - half * r * r);
    }
    /* 4 ulp below the exact factor: the scaled norm can then not exceed the bound after rounding. */
    return bound * r * (1.0f - 4.8e-7f);
}

uint32_t crm_isqrt_ceil64(uint64_t x)
{
    uint64_t rem = x;
    uint64_t root = 0u;
    uint64_t bit = (uint64_t)1 << 62;
    unsigned k;
    for (k = 0u; k < 32u; ++k) {
        if (rem >= root + bit) {
            rem -= root + bit;
            root = (root >> 1) + bit;
        } else {
            root >>= 1;
        }
        bit >>= 2;
    }
    /* root = floor(sqrt(x)); round up unless exact */
    if (rem != 0u) {
        root += 1u;
    }
    return (uint32_t)root;
}

void crm_project_q(int32_t *t, unsigned count, uint64_t sumsq, int32_t bound)
{
    uint32_t r = crm_isqrt_ceil64(sumsq);
    /* factor = floor(bound * 2^31 / r) < 2^31 because r > bound */
    int64_t factor = (int64_t)((((uint64_t)(uint32_t)bound) << 31) / (uint64_t)r);
    unsigned i;
    for (i = 0u; i < count; ++i) {
        int64_t v = (int64_t)t[i];
        int64_t mag = (v < 0) ? -v : v;
        int64_t scaled = (mag * factor) >> 31;
        t[i] = (int32_t)((v < 0) ? -scaled : scaled);
    }
}

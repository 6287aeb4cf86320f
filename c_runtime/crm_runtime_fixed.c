/* crm_runtime_fixed: out-of-line fixed-point helpers (see crm_runtime_fixed.h for the contracts). Integers
 * only: no float type, so nothing here needs a float helper of libgcc on a core without an FPU. */
#include "crm_runtime_fixed.h"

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

uint32_t crm_norm_q(const int32_t t[], unsigned count)
{
    uint64_t sumsq = 0u;
    unsigned i;
    for (i = 0u; i < count; ++i) {
        const int64_t sq = (int64_t)t[i] * (int64_t)t[i];   /* 0 <= sq <= 2^62 */
        const uint64_t usq = (uint64_t)sq;
        sumsq = (usq > ((uint64_t)INT64_MAX - sumsq)) ? (uint64_t)INT64_MAX : (sumsq + usq);
    }
    return crm_isqrt_ceil64(sumsq);
}

void crm_project_q(int32_t *t, unsigned count, uint64_t sumsq, int32_t bound)
{
    const uint64_t r = (uint64_t)crm_isqrt_ceil64(sumsq);
    /* factor = floor(bound * 2^31 / r) < 2^31 because r > bound, by restoring long division: 31 quotient
     * bits, each one shift, one compare and at most one subtract (rem < 2 r < 2^33 throughout). No 64-bit
     * division: libgcc's would add about 700 bytes of text to a core without a 64-bit divide. */
    uint64_t rem = (uint64_t)(uint32_t)bound;
    uint32_t q = 0u;
    int64_t factor;
    unsigned i;
    for (i = 0u; i < 31u; ++i) {
        rem <<= 1;
        q <<= 1;
        if (rem >= r) {
            rem -= r;
            q |= 1u;
        }
    }
    factor = (int64_t)q;
    for (i = 0u; i < count; ++i) {
        int64_t v = (int64_t)t[i];
        int64_t mag = (v < 0) ? -v : v;
        int64_t scaled = (mag * factor) >> 31;
        t[i] = (int32_t)((v < 0) ? -scaled : scaled);
    }
}

int32_t crm_limit_q(int32_t cmd, int32_t prev, int32_t lo, int32_t hi, int32_t du, uint32_t *status)
{
    int32_t out = cmd;
    if (out < lo) {
        out = lo;
        *status |= CRM_STATUS_POS_LIMITED;
    } else if (out > hi) {
        out = hi;
        *status |= CRM_STATUS_POS_LIMITED;
    } else {
        /* within limits */
    }
    if ((int64_t)out > (int64_t)prev + (int64_t)du) {
        out = crm_add_sat32(prev, du);
        *status |= CRM_STATUS_RATE_LIMITED;
    } else if ((int64_t)out < (int64_t)prev - (int64_t)du) {
        out = crm_sub_sat32(prev, du);
        *status |= CRM_STATUS_RATE_LIMITED;
    } else {
        /* within the rate limit */
    }
    return out;
}

/* crm_runtime_fixed: the fixed-point back-end's part of crm_runtime (see crm_runtime.h for the whole).
 *
 * Saturating int32 arithmetic with int64 accumulators, the limiter, clamps, an integer square root, the
 * Frobenius norm and the Theta projection: integers only, no float type, no division. Included by every
 * fixed-point generated module; crm_runtime_fixed.c holds the out-of-line functions. No floating-point
 * compiler flag changes any of it (the generated code of this back-end has no float either).
 *
 * MISRA C:2012 deviations, labelled where they occur:
 *  - Rule 10.1 / 12.2 (implementation-defined right shift of a negative signed value) in crm_rshift_rnd64:
 *    arithmetic shift is required and checked at compile time below.
 */
#ifndef CRM_RUNTIME_FIXED_H
#define CRM_RUNTIME_FIXED_H

#include "crm_runtime.h"

#ifdef __cplusplus
extern "C" {
#endif

/* The fixed-point back-end relies on arithmetic right shift of negative values (gcc, clang, armcc, IAR). */
#if ((-1) >> 1) != -1
#error "crm_runtime: signed right shift is not arithmetic on this compiler"
#endif

/* The raw fixed-point value that marks a y or z_cmd sample as invalid (a sensor known to be bad, a value that
 * did not convert): the generator checks that it is below every declared range of every fixed-point axis, so
 * the step always rejects it, holds the last accepted value and counts it like any out-of-range sample. */
#define CRM_Q_INVALID INT32_MIN

/* Saturate a 64-bit value to int32. Two signed compares (not one wrapping unsigned compare): Frama-C Eva's
 * interval domain proves the fixed-point step free of overflow with this form, not with the other. */
static inline int32_t crm_sat32(int64_t x)
{
    if (x > (int64_t)INT32_MAX) {
        return INT32_MAX;
    }
    if (x < (int64_t)INT32_MIN) {
        return INT32_MIN;
    }
    return (int32_t)x;
}

/* Round-half-up right shift of an accumulator by s bits (1 <= s <= 62), then saturate to int32.
 * MISRA 10.1/12.2 deviation: arithmetic shift of a negative value, checked at compile time above. */
static inline int32_t crm_rshift_rnd64(int64_t acc, unsigned s)
{
    return crm_sat32((acc + ((int64_t)1 << (s - 1u))) >> s);
}

static inline int32_t crm_add_sat32(int32_t a, int32_t b)
{
    return crm_sat32((int64_t)a + (int64_t)b);
}

static inline int32_t crm_sub_sat32(int32_t a, int32_t b)
{
    return crm_sat32((int64_t)a - (int64_t)b);
}

/* Position then rate limit of a raw fixed-point command. prev is the last emitted command (within [lo, hi]),
 * du the largest change per step (> 0). Sets CRM_STATUS_POS_LIMITED or CRM_STATUS_RATE_LIMITED in *status.
 * The result is within [lo, hi] and within du of prev, and prev + du beyond int32 saturates instead of
 * wrapping. Cost: 4 to 6 compares. Out of line: one copy serves every surface of every axis. */
int32_t crm_limit_q(int32_t cmd, int32_t prev, int32_t lo, int32_t hi, int32_t du, uint32_t *status);

/* Clamp to [-lim, lim] (lim >= 0); returns true if it clamped. */
static inline bool crm_clamp_sym_q(int32_t *x, int32_t lim)
{
    if (*x > lim) {
        *x = lim;
        return true;
    }
    if (*x < -lim) {
        *x = -lim;
        return true;
    }
    return false;
}

/* Ceiling of the square root of x, for x < 2^63 (result < 2^32). Bit-by-bit, 32 iterations,
 * no division. Cost: about 200 instructions. */
uint32_t crm_isqrt_ceil64(uint64_t x);

/* Frobenius norm of t[0..count-1] in the entries' own format: ceil(sqrt(sum t[i]^2)) by crm_isqrt_ceil64,
 * integers only, no division. The sum of squares saturates at INT64_MAX (the result is then 3037000500, a
 * bound, not the norm); for Theta, whose ball keeps the sum below theta_max^2 < 2^62, it is exact.
 * Cost: count 64-bit multiply-adds and crm_isqrt_ceil64. */
uint32_t crm_norm_q(const int32_t t[], unsigned count);

/* Projection in fixed point: scale every entry of t[0..count-1] by bound / ceil(sqrt(sumsq)) (Q31 factor,
 * truncated toward zero so that the result is inside the ball). Precondition: sumsq > bound^2, bound > 0.
 * Cost: 31 shift-and-subtract steps (no division) and count 64-bit multiplies. */
void crm_project_q(int32_t *t, unsigned count, uint64_t sumsq, int32_t bound);

#ifdef __cplusplus
}
#endif

#endif /* CRM_RUNTIME_FIXED_H */

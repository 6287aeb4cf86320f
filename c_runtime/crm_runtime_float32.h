/* crm_runtime_float32: the float32 back-end's part of crm_runtime (see crm_runtime.h for the whole).
 *
 * Range checks, the position and rate limiter, clamps, the Frobenius norm and the Theta projection in IEEE 754
 * single precision, without libm. Included by every float32 generated module; crm_runtime_float32.c holds the
 * out-of-line functions.
 */
#ifndef CRM_RUNTIME_FLOAT32_H
#define CRM_RUNTIME_FLOAT32_H

#include "crm_runtime.h"

/* The input checks, the limiter and crm_norm_f rely on NaN and the infinities behaving as IEEE 754 says:
 * every comparison with a NaN is false, so a NaN fails every range check and the limiter holds the last
 * command. A compiler told that no NaN or infinity occurs may fold those comparisons: gcc 12 turns
 * crm_limit_f(NaN, prev = 1, lo = -30, hi = 30, du = 0.25), which gives 1 with CRM_STATUS_POS_LIMITED, into
 * 30 with no flag under -ffast-math (a surface command out of its rate limit, unflagged) and into NaN under
 * -ffinite-math-only. Both compilers name these flags with a predefined macro; the files that use these
 * helpers refuse to build under them. Measured to keep the results, and accepted: -freciprocal-math,
 * -fno-signed-zeros, -fno-trapping-math, -fno-math-errno (bit for bit the default build's), and
 * -fassociative-math, -funsafe-math-optimizations, -ffp-contract=fast (within the float32 tolerance of the
 * back-to-back tests, not bit for bit): firmware/README.md, "Compiler flags". */
#if defined(__FAST_MATH__)
#error "crm_runtime_float32: built with -ffast-math (or -Ofast), which implies -ffinite-math-only: NaN inputs would pass the checks and limits; build the flight code with -fno-fast-math"
#elif defined(__FINITE_MATH_ONLY__) && (__FINITE_MATH_ONLY__ != 0)
#error "crm_runtime_float32: built with -ffinite-math-only: NaN inputs would pass the checks and limits; build the flight code with -fno-finite-math-only"
#endif

#ifdef __cplusplus
extern "C" {
#endif

/* true if lo <= x <= hi; false otherwise, including NaN and +-Inf (every comparison with NaN is false, and
 * the bounds are finite). Valid without isfinite(), so no libm is needed. */
static inline bool crm_in_range_f(float x, float lo, float hi)
{
    return (x >= lo) && (x <= hi);
}

/* Position then rate limit of one surface command. prev is the last emitted command (within [lo, hi]),
 * du the largest change per step (> 0). A non-finite command holds prev. Sets CRM_STATUS_POS_LIMITED or
 * CRM_STATUS_RATE_LIMITED in *status. The result is always within [lo, hi] and within du of prev.
 * Cost: 4 to 6 compares. Out of line: one copy serves every surface of every axis. */
float crm_limit_f(float cmd, float prev, float lo, float hi, float du, uint32_t *status);

/* true if every x[i] is within [lo[i], hi[i]] (NaN and +-Inf fail), else false. Cost: at most 2 n compares. */
bool crm_all_in_range_f(const float x[], const float lo[], const float hi[], unsigned n);

/* Clamp to [-lim, lim]; returns true if it clamped. */
static inline bool crm_clamp_sym_f(float *x, float lim)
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

/* 1 / sqrt(x) for a finite x > 0, within 2 ulp. No libm: an exact power-of-4 range reduction into (1, 4],
 * then Newton's iteration. Cost: at most 75 short loop iterations of the reduction (about 1 per factor 4
 * away from 1) and 6 Newton steps; no division. */
float crm_rsqrt_f(float x);

/* Frobenius norm sqrt(sum t[i]^2) of t[0..count-1], float32, without libm (sumsq * crm_rsqrt_f(sumsq)); 0
 * for a zero matrix. Accuracy: within (count + 3) float32 rounding errors of the exact norm, and 2^-75
 * sqrt(2 count) absolute where the squares underflow (entries below about 1e-19). Any finite entries give a
 * finite result (FLT_MAX where the norm exceeds the float range; entries above 2^40 are summed scaled by
 * 2^-70, exactly); a NaN or infinite entry gives +Inf, never NaN, so that a comparison with a limit trips.
 * count <= 256. Cost: count multiply-adds (2 count below a norm of 2^40) and crm_rsqrt_f. */
float crm_norm_f(const float t[], unsigned count);

/* Scale factor that maps a matrix of squared Frobenius norm sumsq > bound^2 onto the ball of radius bound:
 * bound / sqrt(sumsq), rounded down so the scaled matrix is within the ball despite float rounding.
 * No libm: reciprocal square root by Newton's iteration after an exact power-of-4 range reduction.
 * Precondition: sumsq > bound^2 > 0, both finite. Cost: one division, at most 64 + 6 short loop iterations
 * (about 10 when sumsq is near bound^2, the case of a projection after one update). */
float crm_proj_scale_f(float sumsq, float bound);

/* Projection in float32: scale every entry of t[0..count-1] by crm_proj_scale_f(sumsq, bound), which puts
 * the matrix inside the ball of radius bound. Precondition as crm_proj_scale_f; sumsq is the squared norm
 * of t. Cost: crm_proj_scale_f and count multiplies. */
void crm_project_f(float t[], unsigned count, float sumsq, float bound);

#ifdef __cplusplus
}
#endif

#endif /* CRM_RUNTIME_FLOAT32_H */

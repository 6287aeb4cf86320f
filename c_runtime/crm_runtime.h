/* crm_runtime: the model-independent support library of crmgen-generated flight code.
 *
 * Everything here is independent of any vehicle: saturating fixed-point arithmetic, position and rate
 * limiters, the projection scale factor, fault counters and status flags. Generated modules include this
 * header and check CRM_RUNTIME_ABI at compile time; a change to any type or function signature below bumps it.
 *
 * Memory: no allocation, no globals, no recursion; every loop is bounded by a constant. Cost figures are for
 * one call on a 32-bit core without an FPU divide unless stated otherwise.
 *
 * MISRA C:2012 deviations, labelled where they occur:
 *  - Rule 10.1 / 12.2 (implementation-defined right shift of a negative signed value) in crm_rshift_rnd64:
 *    arithmetic shift is required and checked at compile time below.
 */
#ifndef CRM_RUNTIME_H
#define CRM_RUNTIME_H

#include <stdbool.h>
#include <stdint.h>

#define CRM_RUNTIME_ABI 3

#ifdef __cplusplus
extern "C" {
#endif

/* The fixed-point back-end relies on arithmetic right shift of negative values (gcc, clang, armcc, IAR). */
#if ((-1) >> 1) != -1
#error "crm_runtime: signed right shift is not arithmetic on this compiler"
#endif

/* ---- Error codes ---------------------------------------------------------------------------------------
 * Returned as int32_t by every generated function that can fail (P_set_trim and the accessors), the same for
 * every axis: zero is success, each failure has its own negative code, and a failed call changes nothing. */
#define CRM_OK                     0   /* success */
#define CRM_ERR_INVALID_ARGUMENT (-2)  /* a pointer argument was NULL */
#define CRM_ERR_Y_TRIM_RANGE     (-3)  /* a y_trim entry is outside its declared range (or NaN, +-Inf) */
#define CRM_ERR_U_TRIM_RANGE     (-4)  /* a u_trim entry is outside its surface's position limits (or NaN) */

/* The raw fixed-point value that marks a y or z_cmd sample as invalid (a sensor known to be bad, a value that
 * did not convert): the generator checks that it is below every declared range of every fixed-point axis, so
 * the step always rejects it, holds the last accepted value and counts it like any out-of-range sample. */
#define CRM_Q_INVALID INT32_MIN

/* ---- Status flags (P_out_t.status) ------------------------------------------------------------------- */
#define CRM_STATUS_INPUT_FAULT     0x0001u  /* an input was non-finite or out of its declared range: held */
#define CRM_STATUS_POS_LIMITED     0x0002u  /* a surface command was clipped to its position limit */
#define CRM_STATUS_RATE_LIMITED    0x0004u  /* a surface command was clipped by its rate limit */
#define CRM_STATUS_ADAPT_FROZEN    0x0008u  /* adaptation did not run (adapt == 0 or an input fault) */
#define CRM_STATUS_DEADZONE        0x0010u  /* adaptation enabled but ||S1 e_y|| within the dead-zone */
#define CRM_STATUS_PROJECTED       0x0020u  /* Theta was projected back onto ||Theta||_F <= theta_max */
#define CRM_STATUS_INTEGRATOR_HELD 0x0040u  /* anti-windup: the integral state was frozen or clamped */

/* ---- Fault and event counters (saturate at UINT32_MAX, never wrap) ------------------------------------ */
typedef struct {
    uint32_t steps;            /* calls of the step since init */
    uint32_t input_faults;     /* steps with at least one rejected input */
    uint32_t limited_steps;    /* steps with a position or rate limit active */
    uint32_t projections;      /* steps in which the projection acted */
    uint32_t integrator_held;  /* steps with the integrator frozen or clamped */
} crm_counters_t;

/* Adaptation on the last step, as P_get_adapt_status() reports it. Before the first step every flag is
 * false. Exactly one of adapting, frozen and deadzone is true after a step; projected implies adapting. */
typedef struct {
    bool adapting;         /* the update law, eq. (45), ran */
    bool frozen;           /* it did not run: adapt was false or an input was rejected */
    bool deadzone;         /* it did not run: ||S1 e_y|| within the dead-zone */
    bool projected;        /* it ran and Theta was projected back onto ||Theta||_F <= theta_max */
    uint32_t projections;  /* steps in which the projection acted since init (saturating) */
} crm_adapt_status_t;

/* The adaptation status from the status word of the last step (ignored unless stepped) and the projection
 * counter. Cost: a few compares. Cannot fail. */
static inline crm_adapt_status_t crm_adapt_status(uint32_t last_status, bool stepped, uint32_t projections)
{
    crm_adapt_status_t a;
    a.frozen = stepped && ((last_status & CRM_STATUS_ADAPT_FROZEN) != 0u);
    a.deadzone = stepped && ((last_status & CRM_STATUS_DEADZONE) != 0u);
    a.adapting = stepped && !a.frozen && !a.deadzone;
    a.projected = stepped && ((last_status & CRM_STATUS_PROJECTED) != 0u);
    a.projections = projections;
    return a;
}

/* Increment a counter, saturating (branch-free). Cost: 3 instructions. */
static inline void crm_count(uint32_t *c)
{
    *c += (*c != UINT32_MAX) ? 1u : 0u;
}

/* ---- float32 helpers ---------------------------------------------------------------------------------- */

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

/* ---- fixed-point helpers (int32 signals, int64 accumulators) ------------------------------------------ */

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

/* Position then rate limit of a raw fixed-point command (same contract as crm_limit_f, no NaN case).
 * Out of line, like crm_limit_f. */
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

#endif /* CRM_RUNTIME_H */

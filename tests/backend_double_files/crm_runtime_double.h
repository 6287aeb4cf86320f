/* crm_runtime_double: the runtime part of the tests' double back-end (see crm_runtime.h for the whole).
 *
 * Range checks, the position and rate limiter, clamps, the Frobenius norm and the Theta projection in IEEE 754
 * double precision, for a host; crm_runtime_double.c holds the out-of-line functions (sqrt of libm).
 */
#ifndef CRM_RUNTIME_DOUBLE_H
#define CRM_RUNTIME_DOUBLE_H

#include "crm_runtime.h"

#ifdef __cplusplus
extern "C" {
#endif

/* true if lo <= x <= hi; false for NaN and +-Inf (the bounds are finite). */
static inline bool crm_in_range_d(double x, double lo, double hi)
{
    return (x >= lo) && (x <= hi);
}

/* Position then rate limit of one surface command, as crm_limit_f: a NaN command holds prev; sets
 * CRM_STATUS_POS_LIMITED or CRM_STATUS_RATE_LIMITED in *status; the result is within [lo, hi] and du of prev. */
double crm_limit_d(double cmd, double prev, double lo, double hi, double du, uint32_t *status);

/* true if every x[i] is within [lo[i], hi[i]] (NaN and +-Inf fail). */
bool crm_all_in_range_d(const double x[], const double lo[], const double hi[], unsigned n);

/* Clamp to [-lim, lim]; returns true if it clamped. */
static inline bool crm_clamp_sym_d(double *x, double lim)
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

/* Frobenius norm sqrt(sum t[i]^2) of t[0..count-1]. */
double crm_norm_d(const double t[], unsigned count);

/* t *= bound / sqrt(sumsq): the matrix of squared Frobenius norm sumsq onto the ball of radius bound. */
void crm_project_d(double t[], unsigned count, double sumsq, double bound);

#ifdef __cplusplus
}
#endif

#endif /* CRM_RUNTIME_DOUBLE_H */

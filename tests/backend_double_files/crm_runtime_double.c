/* crm_runtime_double: the out-of-line functions of crm_runtime_double.h. */
#include <math.h>

#include "crm_runtime_double.h"

double crm_limit_d(double cmd, double prev, double lo, double hi, double du, uint32_t *status)
{
    double out = cmd;
    if (!(out >= lo)) {            /* below lo, or NaN (which holds prev) */
        out = (out < lo) ? lo : prev;
        *status |= CRM_STATUS_POS_LIMITED;
    } else if (out > hi) {
        out = hi;
        *status |= CRM_STATUS_POS_LIMITED;
    } else {
        /* within limits */
    }
    if (out > prev + du) {
        out = prev + du;
        *status |= CRM_STATUS_RATE_LIMITED;
    } else if (out < prev - du) {
        out = prev - du;
        *status |= CRM_STATUS_RATE_LIMITED;
    } else {
        /* within the rate limit */
    }
    if (!(out >= lo)) {
        out = lo;
    } else if (out > hi) {
        out = hi;
    } else {
        /* the normal case */
    }
    return out;
}

bool crm_all_in_range_d(const double x[], const double lo[], const double hi[], unsigned n)
{
    unsigned i;
    for (i = 0u; i < n; ++i) {
        if (!crm_in_range_d(x[i], lo[i], hi[i])) {
            return false;
        }
    }
    return true;
}

double crm_norm_d(const double t[], unsigned count)
{
    double sumsq = 0.0;
    unsigned i;
    for (i = 0u; i < count; ++i) {
        sumsq += t[i] * t[i];
    }
    return sqrt(sumsq);
}

void crm_project_d(double t[], unsigned count, double sumsq, double bound)
{
    const double k = bound / sqrt(sumsq);
    unsigned i;
    for (i = 0u; i < count; ++i) {
        t[i] *= k;
    }
}

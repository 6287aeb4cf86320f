/* crm_runtime_float32: out-of-line float32 helpers (see crm_runtime_float32.h for the contracts). */
#include <math.h>   /* INFINITY only: no libm function is called */

#include "crm_runtime_float32.h"

static float crm_rsqrt_above_1_f(float x)
{
    float v = x;
    float scale = 1.0f;
    float r;
    unsigned k;
    for (k = 0u; k < 64u; ++k) {          /* bounded: a finite float is below 4^64 */
        if (v <= 4.0f) {
            break;
        }
        v *= 0.25f;
        scale *= 0.5f;
    }
    r = 1.25f - (0.1875f * v);
    for (k = 0u; k < 6u; ++k) {
        r = r * (1.5f - (0.5f * v * r * r));
    }
    return r * scale;
}

float crm_rsqrt_f(float x)
{
    /* x <= 1: scale up into (1, 4] first (1/sqrt(x) = 2 / sqrt(4 x)). */
    float v = x;
    float scale = 1.0f;
    unsigned k;
    for (k = 0u; k < 75u; ++k) {          /* bounded: the smallest subnormal float is 4^-74.5 */
        if (v > 1.0f) {
            break;
        }
        v *= 4.0f;
        scale *= 2.0f;
    }
    return crm_rsqrt_above_1_f(v) * scale;
}

/* sqrt(x) = x / sqrt(x) for a finite x >= 0. The factor 1 / sqrt(x) lies in [0, 1] for x >= 1 and in
 * [0, 2^75] below (the smallest subnormal is 2^-149); it is clamped there, which changes no value, so that
 * the product is bounded on each path also for an analysis that does not relate the factor to x. */
static float crm_sqrt_nonneg_f(float x)
{
    float k;
    if (!(x > 0.0f)) {
        return 0.0f;
    }
    k = crm_rsqrt_f(x);
    k = (k < 0.0f) ? 0.0f : k;
    if (x >= 1.0f) {
        return x * ((k > 1.0f) ? 1.0f : k);
    }
    return x * ((k > 3.77789319e22f) ? 3.77789319e22f : k);   /* 2^75 */
}

float crm_norm_f(const float t[], unsigned count)
{
    /* The entries scaled by 2^-70 (exact but where a scaled entry underflows, below 2^-79 of the largest one
     * when this sum is used) square without overflow for any finite entry: each square is below 2^116. */
    const float down = 8.47032947e-22f;     /* 2^-70 */
    const float up = 1.18059162e21f;        /* 2^70 */
    const float big = 1.12589991e15f;       /* 2^50 */
    float sumsq = 0.0f;
    unsigned i;
    for (i = 0u; i < count; ++i) {
        const float a = t[i] * down;
        sumsq += a * a;
    }
    if (!(sumsq <= 3.40282347e38f)) {
        return INFINITY;                    /* a NaN or infinite entry */
    }
    if (sumsq > 8.67361738e-19f) {          /* 2^-60: the norm exceeds 2^40, use the scaled sum */
        const float r = crm_sqrt_nonneg_f(sumsq);
        if (r > 2.88230358971842560e17f) {   /* FLT_MAX 2^-70, exact: below it r up <= FLT_MAX */
            return 3.40282347e38f;
        }
        return r * up;
    }
    /* Every entry is at most about 2^40 here: the clamp at 2^50 changes nothing, and it bounds each square
     * (count <= 256 of them below 2^100) for a reader without that relation, such as an interval analysis. */
    sumsq = 0.0f;
    for (i = 0u; i < count; ++i) {
        const float a = (t[i] > big) ? big : ((t[i] < -big) ? -big : t[i]);
        sumsq += a * a;
    }
    return crm_sqrt_nonneg_f(sumsq);
}

float crm_proj_scale_f(float sumsq, float bound)
{
    /* bound / sqrt(sumsq) = 1 / sqrt(x) with x = sumsq / bound^2 > 1, and 4 ulp below the exact factor: the
     * scaled norm can then not exceed the bound after rounding. */
    return crm_rsqrt_above_1_f(sumsq / (bound * bound)) * (1.0f - 4.8e-7f);
}

void crm_project_f(float t[], unsigned count, float sumsq, float bound)
{
    const float k = crm_proj_scale_f(sumsq, bound);
    unsigned i;
    for (i = 0u; i < count; ++i) {
        t[i] *= k;
    }
}

float crm_limit_f(float cmd, float prev, float lo, float hi, float du, uint32_t *status)
{
    float out = cmd;
    if (!(out >= lo)) {            /* below lo, or NaN */
        /* Here out < lo fails for a NaN only, which holds prev. An ordered comparison, not out != out: no
         * float equality, so that builds with -Wfloat-equal -Werror (PX4's) take the file unchanged. */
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
    if (!(out >= lo)) {            /* only if prev broke its contract (NaN or outside [lo, hi]) */
        out = lo;
    } else if (out > hi) {
        out = hi;
    } else {
        /* the normal case */
    }
    return out;
}

bool crm_all_in_range_f(const float x[], const float lo[], const float hi[], unsigned n)
{
    unsigned i;
    for (i = 0u; i < n; ++i) {
        if (!crm_in_range_f(x[i], lo[i], hi[i])) {
            return false;
        }
    }
    return true;
}

/* libFuzzer harness: one generated controller step (either back-end) fed arbitrary bytes as inputs.
 *
 * Built once per (back-end, axis) with -DFZ_PREFIX=<prefix> -include <prefix>.h and the rendered
 * fuzz_limits.h. The input is a trim (possibly refused) and then a sequence of steps; each step takes a flag
 * byte and raw values for y and z_cmd: any bit pattern (NaN, Inf, out of range, in range), or, with a flag
 * bit, a value mapped into the declared range so that the CRM and the adaptive law really evolve; a count
 * byte repeats a step to drive long runs. After every step:
 *   - every command is finite, within its position limits and within one rate step of the last one;
 *   - an input outside its declared range (or non-finite) sets CRM_STATUS_INPUT_FAULT and freezes Theta
 *     (bit for bit unchanged) and the status says CRM_STATUS_ADAPT_FROZEN;
 *   - Theta stays inside the projection ball, ||Theta||_F <= theta_max (float32: up to rounding, 1e-5);
 *   - the accessors agree with the state: <prefix>_get_theta_norm with the norm computed here (fixed: the
 *     exact ceiling of the integer square root; float32: within the header's relative error FZ_NORM_REL_ERR,
 *     or 1e-21 where the squares underflow), <prefix>_get_adapt_status
 *     with the status word (exactly one mode, projected only when adapting), <prefix>_get_counters with the
 *     state's counters and the step count; every accessor refuses a NULL argument;
 *   - <prefix>_set_trim (at the start and, by a flag bit, before any step) with arbitrary bytes and, by flag
 *     bits, NULL arguments returns the code of the first rule the call breaks and leaves the state bit for bit
 *     unchanged on error (memcmp against a copy).
 * White-box: Theta is read from the private state, to check it bit for bit and entry by entry.
 */
#include <float.h>

#include "fuzz_common.h"
#include "fuzz_limits.h"

#define FZ_CAT_(a, b) a##b
#define FZ_CAT(a, b) FZ_CAT_(a, b)
#define FZ(name) FZ_CAT(FZ_PREFIX, name)

typedef FZ(_real_t) real_t;

static real_t value_in(fz_reader_t *r, int mapped, real_t lo, real_t hi)
{
#if FZ_FIXED
    uint32_t b = fz_u32(r);
    if (mapped) {
        uint64_t span = (uint64_t)((int64_t)hi - (int64_t)lo) + 1u;
        return (real_t)((int64_t)lo + (int64_t)((uint64_t)b % span));
    }
    return (real_t)b;
#else
    if (mapped) {
        float t = (float)fz_u32(r) * 2.3283064e-10f;   /* [0, 1] */
        float v = lo + (hi - lo) * t;
        return (v < lo) ? lo : ((v > hi) ? hi : v);
    }
    return fz_f32(r);
#endif
}

static int in_range(real_t v, real_t lo, real_t hi)
{
    return (v >= lo) && (v <= hi);   /* false for NaN */
}

static FZ(_t) ctl;

/* P_set_trim with a trim read from the input (arbitrary bytes, or with a flag bit mapped into the declared
 * ranges) and, by flag bits, NULL arguments: the code is the one the header names for the first range the
 * trim breaks, an error leaves the state bit for bit unchanged, a success stores the trim (and, before the
 * first step, starts the rate limiter there: prev follows). */
static void set_trim_checked(fz_reader_t *r, real_t prev[FZ_NU], unsigned steps)
{
    static FZ(_t) before;
    real_t ytrim[FZ_NY];
    real_t utrim[FZ_NU];
    unsigned i;
    uint8_t tf = fz_u8(r);
    int y_ok = 1;
    int u_ok = 1;
    for (i = 0u; i < FZ_NY; ++i) {
        ytrim[i] = value_in(r, (tf & 1u) != 0u, fz_y_lo[i], fz_y_hi[i]);
        y_ok = y_ok && in_range(ytrim[i], fz_y_lo[i], fz_y_hi[i]);
    }
    for (i = 0u; i < FZ_NU; ++i) {
        utrim[i] = value_in(r, (tf & 2u) != 0u, fz_u_lo[i], fz_u_hi[i]);
        u_ok = u_ok && in_range(utrim[i], fz_u_lo[i], fz_u_hi[i]);
    }
    int nulls = (tf & 0x70u) != 0u;
    int32_t want = nulls ? CRM_ERR_INVALID_ARGUMENT :
                   (!y_ok ? CRM_ERR_Y_TRIM_RANGE : (!u_ok ? CRM_ERR_U_TRIM_RANGE : CRM_OK));
    memcpy(&before, &ctl, sizeof before);
    int32_t rc = FZ(_set_trim)(((tf & 0x10u) != 0u) ? NULL : &ctl, ((tf & 0x20u) != 0u) ? NULL : ytrim,
                               ((tf & 0x40u) != 0u) ? NULL : utrim);
    FZ_CHECK(rc == want, "set_trim returned %ld, expected %ld", (long)rc, (long)want);
    if (rc != CRM_OK) {
        FZ_CHECK(memcmp(&before, &ctl, sizeof ctl) == 0, "set_trim changed the state on error %ld", (long)rc);
        return;
    }
    FZ_CHECK(memcmp(ctl.y_trim, ytrim, sizeof ytrim) == 0 && memcmp(ctl.u_trim, utrim, sizeof utrim) == 0 &&
             memcmp(ctl.y_hold, ytrim, sizeof ytrim) == 0, "set_trim did not store the trim");
    if (steps == 0u) {
        for (i = 0u; i < FZ_NU; ++i) {
            prev[i] = utrim[i];   /* the rate limiter starts from the trim */
        }
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    fz_reader_t r = { data, size, 0u };
    FZ(_in_t) in;
    FZ(_out_t) out;
    real_t prev[FZ_NU] = { 0 };
    real_t theta_before[FZ_NX][FZ_NU];
    unsigned i;
    unsigned j;
    unsigned steps = 0u;

    FZ(_init)(&ctl);
    set_trim_checked(&r, prev, 0u);
    while (fz_more(&r) && steps < 20000u) {
        uint8_t flags = fz_u8(&r);
        unsigned reps = 1u + (unsigned)fz_u8(&r);
        int valid = 1;
        for (i = 0u; i < FZ_NY; ++i) {
            in.y[i] = value_in(&r, (flags & 1u) != 0u, fz_y_lo[i], fz_y_hi[i]);
            valid = valid && in_range(in.y[i], fz_y_lo[i], fz_y_hi[i]);
        }
        for (i = 0u; i < FZ_NZ; ++i) {
            in.z_cmd[i] = value_in(&r, (flags & 2u) != 0u, fz_z_lo[i], fz_z_hi[i]);
            valid = valid && in_range(in.z_cmd[i], fz_z_lo[i], fz_z_hi[i]);
        }
        in.adapt = (flags & 4u) != 0u;
        if ((flags & 8u) != 0u) {
            set_trim_checked(&r, prev, steps);   /* a new trim in flight */
        }
        for (unsigned k = 0u; k < reps && steps < 20000u; ++k, ++steps) {
            memcpy(theta_before, ctl.theta, sizeof theta_before);
            FZ(_step)(&ctl, &in, &out);
            for (j = 0u; j < FZ_NU; ++j) {
                real_t u = out.u[j];
#if FZ_FIXED
                long long du = (long long)u - (long long)prev[j];
                FZ_CHECK(u >= fz_u_lo[j] && u <= fz_u_hi[j], "u[%u] = %ld outside its limits", j, (long)u);
                FZ_CHECK(du >= -(long long)fz_du[j] && du <= (long long)fz_du[j], "u[%u] moved %lld > %ld",
                         j, du, (long)fz_du[j]);
#else
                FZ_CHECK(isfinite(u), "u[%u] not finite", j);
                FZ_CHECK(u >= fz_u_lo[j] && u <= fz_u_hi[j], "u[%u] = %g outside its limits", j, (double)u);
                /* prev + du is rounded once to float: allow one rounding of the larger magnitude */
                FZ_CHECK(fabsf(u - prev[j]) <= fz_du[j] + 2.0f * FLT_EPSILON * fmaxf(fabsf(u), fabsf(prev[j])),
                         "u[%u] moved %.9g > %.9g", j, (double)(u - prev[j]), (double)fz_du[j]);
#endif
                prev[j] = u;
            }
            if (!valid) {
                FZ_CHECK((out.status & CRM_STATUS_INPUT_FAULT) != 0u, "invalid input not flagged");
                FZ_CHECK((out.status & CRM_STATUS_ADAPT_FROZEN) != 0u, "adaptation not frozen on invalid input");
                FZ_CHECK(memcmp(theta_before, ctl.theta, sizeof theta_before) == 0, "Theta moved on invalid input");
            } else {
                FZ_CHECK((out.status & CRM_STATUS_INPUT_FAULT) == 0u, "valid input flagged as a fault");
            }
            {
                crm_adapt_status_t a;
                const crm_counters_t *c = FZ(_get_counters)(&ctl);
                FZ_CHECK(FZ(_get_adapt_status)(NULL, &a) == CRM_ERR_INVALID_ARGUMENT &&
                         FZ(_get_adapt_status)(&ctl, NULL) == CRM_ERR_INVALID_ARGUMENT, "get_adapt_status took a NULL");
                FZ_CHECK(FZ(_get_adapt_status)(&ctl, &a) == CRM_OK, "get_adapt_status failed");
                FZ_CHECK(c == &ctl.counters && FZ(_get_counters)(NULL) == NULL, "get_counters: wrong pointer");
                FZ_CHECK(c->steps == steps + 1u && a.projections == c->projections,
                         "counters: %lu steps counted after %u, projections %lu vs %lu", (unsigned long)c->steps,
                         steps + 1u, (unsigned long)a.projections, (unsigned long)c->projections);
                FZ_CHECK(a.adapting + a.frozen + a.deadzone == 1 && (!a.projected || a.adapting),
                         "adapt status: not exactly one mode after a step");
                FZ_CHECK(a.frozen == (!in.adapt || !valid), "adapt status frozen = %d", (int)a.frozen);
                FZ_CHECK(a.deadzone == ((out.status & CRM_STATUS_DEADZONE) != 0u) &&
                         a.projected == ((out.status & CRM_STATUS_PROJECTED) != 0u) &&
                         a.adapting == (in.adapt && valid && ((out.status & CRM_STATUS_DEADZONE) == 0u)),
                         "adapt status disagrees with the status word and the step's inputs");
            }
#if FZ_FIXED
            long long ss = 0;
#else
            double ss = 0.0;
#endif
            for (i = 0u; i < FZ_NX; ++i) {
                for (j = 0u; j < FZ_NU; ++j) {
#if FZ_FIXED
                    ss += (long long)ctl.theta[i][j] * ctl.theta[i][j];
#else
                    ss += (double)ctl.theta[i][j] * (double)ctl.theta[i][j];
#endif
#if FZ_FIXED
                    FZ_CHECK(ctl.theta[i][j] >= -fz_theta_max && ctl.theta[i][j] <= fz_theta_max,
                             "Theta[%u][%u] = %ld beyond the bound", i, j, (long)ctl.theta[i][j]);
#else
                    FZ_CHECK(isfinite(ctl.theta[i][j]) && fabsf(ctl.theta[i][j]) <= fz_theta_max * 1.00001f,
                             "Theta[%u][%u] = %g beyond the bound", i, j, (double)ctl.theta[i][j]);
#endif
                }
            }
            real_t norm = (real_t)7;
            FZ_CHECK(FZ(_get_theta_norm)(NULL, &norm) == CRM_ERR_INVALID_ARGUMENT && norm == (real_t)7 &&
                     FZ(_get_theta_norm)(&ctl, NULL) == CRM_ERR_INVALID_ARGUMENT, "get_theta_norm took a NULL");
            FZ_CHECK(FZ(_get_theta_norm)(&ctl, &norm) == CRM_OK, "get_theta_norm failed");
#if FZ_FIXED
            FZ_CHECK(ss <= (long long)fz_theta_max * fz_theta_max, "||Theta||_F^2 = %lld beyond the ball", ss);
            FZ_CHECK((long long)norm * norm >= ss && (norm == 0 || (long long)(norm - 1) * (norm - 1) < ss),
                     "get_theta_norm = %ld is not ceil(sqrt(%lld))", (long)norm, ss);
#else
            FZ_CHECK(ss <= (double)fz_theta_max * (double)fz_theta_max * 1.00002, "||Theta||_F^2 = %g beyond the ball",
                     ss);
            FZ_CHECK(fabs((double)norm - sqrt(ss)) <= FZ_NORM_REL_ERR * sqrt(ss) + 1e-21,
                     "get_theta_norm = %.9g, sqrt = %.9g", (double)norm, sqrt(ss));
#endif
        }
    }
    if (getenv("FZ_REPORT") != NULL) {
        /* what an input exercised (verify/fuzz.py coverage of the projection and the limiters) */
        const crm_counters_t *c = FZ(_get_counters)(&ctl);
        fprintf(stderr, "fz_report steps=%u projections=%u limited=%u input_faults=%u\n", steps,
                (unsigned)c->projections, (unsigned)c->limited_steps, (unsigned)c->input_faults);
    }
    return 0;
}

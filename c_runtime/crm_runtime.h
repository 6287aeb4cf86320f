/* crm_runtime: the model-independent support library of crmgen-generated flight code.
 *
 * Everything here is independent of any vehicle. The library comes in three parts, so that an image holds
 * only what its back-end uses whatever its linker flags (no --gc-sections needed):
 *   crm_runtime.h                   both back-ends: ABI number, error codes, status flags, counters, the
 *                                   adaptation status (this header: nothing out of line, no float);
 *   crm_runtime_float32.h / .c      the float32 back-end: range checks, limiter, clamps, norm, projection;
 *   crm_runtime_fixed.h / .c        the fixed-point back-end: saturating arithmetic, limiter, clamps, integer
 *                                   square root, norm, projection; no float type, so an image for a core
 *                                   without an FPU references no float helper of libgcc.
 * A generated module includes the header of its back-end, which includes this one, and checks
 * CRM_RUNTIME_ABI at compile time; a change to any type, macro or function signature of these headers, or a
 * declaration moved from one to another, bumps it.
 *
 * Memory: no allocation, no globals, no recursion; every loop is bounded by a constant. Cost figures are for
 * one call on a 32-bit core without an FPU divide unless stated otherwise.
 */
#ifndef CRM_RUNTIME_H
#define CRM_RUNTIME_H

#include <stdbool.h>
#include <stdint.h>

#define CRM_RUNTIME_ABI 4

#ifdef __cplusplus
extern "C" {
#endif

/* ---- Error codes ---------------------------------------------------------------------------------------
 * Returned as int32_t by every generated function that can fail (P_set_trim and the accessors), the same for
 * every axis: zero is success, each failure has its own negative code, and a failed call changes nothing. */
#define CRM_OK                     0   /* success */
#define CRM_ERR_INVALID_ARGUMENT (-2)  /* a pointer argument was NULL */
#define CRM_ERR_Y_TRIM_RANGE     (-3)  /* a y_trim entry is outside its declared range (or NaN, +-Inf) */
#define CRM_ERR_U_TRIM_RANGE     (-4)  /* a u_trim entry is outside its surface's position limits (or NaN) */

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

#ifdef __cplusplus
}
#endif

#endif /* CRM_RUNTIME_H */

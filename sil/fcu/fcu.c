/* crmgen SIL flight computer: init, the step of both axes, the status read-out, the counting helper.
 * Contract in fcu.h; the other jobs in fcu_can.c, fcu_gcs.c, fcu_surface.c and fcu_time.c (fcu_internal.h). */
#include "fcu_internal.h"

#include <math.h>
#include <string.h>

fcu_state_t fcu_state;

/* Counters saturate instead of wrapping: a counter that went back to 0 would hide a fault. */
void fcu_count_add(uint32_t *counter, uint64_t n)
{
    *counter = ((uint64_t)(UINT32_MAX - *counter) < n) ? UINT32_MAX : (uint32_t)(*counter + n);
}

void fcu_set_nan(float *v, uint32_t n)
{
    for (uint32_t i = 0u; i < n; i++) {
        v[i] = NAN;
    }
}

int fcu_init(const fcu_config_t *cfg)
{
    memset(&fcu_state, 0, sizeof fcu_state);
    fcu_state.config = *cfg;
    fcu_gcs_init();
    fcu_can_init();
    fcu_set_nan(fcu_state.status.sig, FCU_N_SIG);
    fcu_set_nan(fcu_state.status.surf_pos_deg, FCU_N_SURF);
    for (uint32_t i = 0u; i < FCU_N_SURF; i++) {
        fcu_state.status.u_cmd_deg[i] = cfg->u_trim_deg[i];
    }
    fcu_state.status.phi_cmd_rad = cfg->phi_cmd_rad;
    fcu_state.status.q_cmd_rad_s = cfg->q_cmd_rad_s;
    fcu_state.status.adapt = cfg->adapt;
    int refused = fcu_axes_init(cfg->y_trim, cfg->u_trim_deg);
    fcu_state.status.counters.trim_refused = (uint32_t)refused;
    if (refused != 0) {
        fcu_state.status.flags |= FCU_FLAG_TRIM_REFUSED;
    }
    return refused;
}

/* ---- the step ---- */

void fcu_step(uint64_t t_us, const float sig[FCU_N_SIG])
{
    fcu_state.status.t_us = t_us;
    memcpy(fcu_state.status.sig, sig, sizeof fcu_state.status.sig);
    float cmd[FCU_N_CMD];
    cmd[FCU_CMD_PHI] = fcu_state.status.phi_cmd_rad;
    cmd[FCU_CMD_Q] = fcu_state.status.q_cmd_rad_s;
    fcu_axes_step(sig, cmd, fcu_state.status.adapt, fcu_state.status.u_cmd_deg);
    fcu_axes_telemetry(&fcu_state.status.axes);
    fcu_counters_t *const counters = &fcu_state.status.counters;
    const uint32_t faults_lon = (fcu_axes_lon_index >= 0) ? fcu_state.status.axes.faults[fcu_axes_lon_index] : 0u;
    const uint32_t faults_lat = (fcu_axes_lat_index >= 0) ? fcu_state.status.axes.faults[fcu_axes_lat_index] : 0u;
    /* a fault count that moved: this step's input was refused by an axis */
    fcu_state.adapt_frozen = (uint8_t)((faults_lon != counters->faults_lon) || (faults_lat != counters->faults_lat));
    counters->faults_lon = faults_lon;  /* the flight code's own counts (saturating there), copied */
    counters->faults_lat = faults_lat;
    fcu_count_add(&counters->steps, 1u);
    if (fcu_state.config.servo_hil == 0u) {
        fcu_can_send_commands(); /* over HIL the caller sends u_cmd_deg itself: no frame would be drained */
    }
    fcu_gcs_telemetry();
}

int fcu_step_sample(uint64_t t_us, const float sig[FCU_N_SIG])
{
    if (fcu_time_accept(t_us) == 0) {
        return 0;
    }
    fcu_step(t_us, sig);
    return 1;
}

void fcu_get_status(fcu_status_t *s)
{
    *s = fcu_state.status;
}

size_t fcu_sizeof(int which)
{
    switch (which) {
    case FCU_SIZEOF_STATUS: return sizeof(fcu_status_t);
    case FCU_SIZEOF_CONFIG: return sizeof(fcu_config_t);
    case FCU_SIZEOF_CAN_FRAME: return sizeof(fcu_can_frame_t);
    default: return 0u;
    }
}

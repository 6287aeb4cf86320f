/* crmgen SIL flight computer, surface monitor: each servo's reported position against the last command
 * sent to it (FCU_SURF_BAND_deg in fcu.h: the band and why). */
#include "fcu_internal.h"

void fcu_surface_check(uint32_t surface, float pos_deg)
{
    const uint32_t i = surface;
    const uint32_t bit = FCU_FLAG_SURF_ELEV << i;
    if (fcu_state.cmd_sent[i] == 0u) {
        fcu_state.surf_run_out[i] = 0u;
        fcu_state.surf_run_in[i] = 0u;
        return;
    }
    const float err = fcu_state.cmd_sent_deg[i] - pos_deg;
    if ((err <= FCU_SURF_BAND_deg) && (err >= -FCU_SURF_BAND_deg)) {
        fcu_state.surf_run_out[i] = 0u;
        if ((fcu_state.status.flags & bit) != 0u) {
            fcu_state.surf_run_in[i]++;
            if (fcu_state.surf_run_in[i] >= FCU_SURF_FAULT_SAMPLES) {
                fcu_state.status.flags &= ~bit;
                fcu_state.surf_run_in[i] = 0u;
            }
        }
        return;
    }
    fcu_state.surf_run_in[i] = 0u;
    if (fcu_state.surf_run_out[i] < FCU_SURF_FAULT_SAMPLES) {
        fcu_state.surf_run_out[i]++;
    }
    if ((fcu_state.surf_run_out[i] >= FCU_SURF_FAULT_SAMPLES) && ((fcu_state.status.flags & bit) == 0u)) {
        fcu_state.status.flags |= bit;
        fcu_counters_t *const counters = &fcu_state.status.counters;
        uint32_t *const declared = (i == FCU_SURF_ELEV) ? &counters->surf_fault_elev
                                   : ((i == FCU_SURF_AIL) ? &counters->surf_fault_ail : &counters->surf_fault_rud);
        fcu_count_add(declared, 1u);
        fcu_gcs_status_all(1u); /* declared in telemetry at once, not at the next status period */
    }
}


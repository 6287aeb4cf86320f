/* Shared part of the FCU harnesses (CAN and MAVLink paths): a configuration at the design's trim, the checks
 * made after every step of the flight computer, and the draining of its output queues. */
#ifndef CRMGEN_FUZZ_FCU_H
#define CRMGEN_FUZZ_FCU_H

#include "fuzz_common.h"
#include "fuzz_limits.h"

#include "fcu.h"
#include "ghv.h"

static void fz_fcu_init(void)
{
    fcu_config_t cfg;
    memset(&cfg, 0, sizeof cfg);
    for (unsigned i = 0u; i < FCU_N_SURF; ++i) {
        cfg.surf_limit_deg[i] = fz_surf_hi[i];
    }
    cfg.adapt = 1u;
    int refused = fcu_init(&cfg);
    FZ_CHECK(refused == 0, "fcu_init refused a zero trim on %d axes", refused);
}

/* After a step: the commands the FCU holds and the servo frames it queued are finite and within limits,
 * the rejection counters add up, and every queued frame carries a good CRC. */
static void fz_fcu_check(void)
{
    fcu_status_t st;
    fcu_get_status(&st);
    for (unsigned i = 0u; i < FCU_N_SURF; ++i) {
        FZ_CHECK(isfinite(st.u_cmd_deg[i]), "surface %u command not finite", i);
        FZ_CHECK(st.u_cmd_deg[i] >= fz_surf_lo[i] && st.u_cmd_deg[i] <= fz_surf_hi[i],
                 "surface %u command %g outside its limits", i, (double)st.u_cmd_deg[i]);
    }
    FZ_CHECK(st.counters.can_rejected == st.counters.can_bad_id + st.counters.can_bad_len + st.counters.can_bad_crc + st.counters.can_repeated,
             "rejection counters do not add up");
    fcu_can_frame_t f;
    while (fcu_can_tx(&f) != 0) {
        FZ_CHECK(f.len == 8u, "servo frame of length %u", (unsigned)f.len);
        FZ_CHECK(fcu_crc8(f.id, f.data) == f.data[7], "servo frame with a bad CRC");
        float deg;
        if (f.id == GHV_SRV_CMD_ELEV_FRAME_ID) {
            struct ghv_srv_cmd_elev_t m;
            (void)ghv_srv_cmd_elev_unpack(&m, f.data, 8u);
            deg = ghv_srv_cmd_elev_cmd_decode(m.cmd);
        } else if (f.id == GHV_SRV_CMD_AIL_FRAME_ID) {
            struct ghv_srv_cmd_ail_t m;
            (void)ghv_srv_cmd_ail_unpack(&m, f.data, 8u);
            deg = ghv_srv_cmd_ail_cmd_decode(m.cmd);
        } else {
            FZ_CHECK(f.id == GHV_SRV_CMD_RUD_FRAME_ID, "unexpected frame id 0x%x", (unsigned)f.id);
            struct ghv_srv_cmd_rud_t m;
            (void)ghv_srv_cmd_rud_unpack(&m, f.data, 8u);
            deg = ghv_srv_cmd_rud_cmd_decode(m.cmd);
        }
        /* one count of the frame's scale of slack for the encoding */
        FZ_CHECK(deg >= -30.01f && deg <= 30.01f && isfinite(deg), "servo frame command %g deg", (double)deg);
    }
    uint8_t buf[300];
    while (fcu_gcs_tx(buf, sizeof buf) != 0u) {
    }
}

#endif

/* libFuzzer harness: the FCU's ground link (the MAVLink parser of the mavgen-generated C headers of
 * sil/mavlink/crmgen.xml, then the FCU's CRM_SETPOINT handling: target check, range and NaN refusal,
 * adaptation switch), interleaved with steps so that accepted set-points reach the controllers.
 * The input is a sequence of chunks, each one datagram; a chunk's first byte selects: raw bytes to the
 * parser (garbage, cut or corrupted packets), a well-framed CRM_SETPOINT with fuzzed fields (any float bit patterns), or a
 * number of steps on a nominal sample. Checks: fuzz_fcu.h after every step; the FCU's set-point is always
 * one it may accept (finite, within the design's command range). */
#include "fuzz_fcu.h"

#include "crmgen/mavlink.h"

static void steps(unsigned n, uint64_t *t_us)
{
    float sig[FCU_N_SIG];
    memset(sig, 0, sizeof sig);
    for (unsigned k = 0u; k < n; ++k) {
        *t_us += 2500u;
        fcu_step_sample(*t_us, sig);
        fz_fcu_check();
        fcu_status_t st;
        fcu_get_status(&st);
        FZ_CHECK(isfinite(st.phi_cmd_rad) && st.phi_cmd_rad >= fcu_axes_cmd_min[FCU_CMD_PHI]
                 && st.phi_cmd_rad <= fcu_axes_cmd_max[FCU_CMD_PHI], "roll set-point %g accepted",
                 (double)st.phi_cmd_rad);
        FZ_CHECK(isfinite(st.q_cmd_rad_s) && st.q_cmd_rad_s >= fcu_axes_cmd_min[FCU_CMD_Q]
                 && st.q_cmd_rad_s <= fcu_axes_cmd_max[FCU_CMD_Q], "pitch-rate set-point %g accepted",
                 (double)st.q_cmd_rad_s);
        FZ_CHECK(st.adapt <= 1u, "adapt = %u", (unsigned)st.adapt);
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    fz_reader_t r = { data, size, 0u };
    uint64_t t_us = 0u;
    fz_fcu_init();
    while (fz_more(&r)) {
        uint8_t sel = fz_u8(&r);
        if (sel < 0x80u) {
            /* raw bytes: sel + 1 of them */
            uint8_t buf[128];
            size_t n = 0u;
            while (n <= sel && fz_more(&r)) {
                buf[n++] = fz_u8(&r);
            }
            (void)fcu_gcs_rx(buf, n);
        } else if (sel < 0xC0u) {
            mavlink_message_t msg;
            uint8_t buf[MAVLINK_MAX_PACKET_LEN];
            uint8_t target = fz_u8(&r);
            uint16_t seq = (uint16_t)(fz_u8(&r) | ((unsigned)fz_u8(&r) << 8));
            float phi = fz_f32(&r);
            float q = fz_f32(&r);
            uint8_t adapt = fz_u8(&r);
            (void)mavlink_msg_crm_setpoint_pack(255u, 190u, &msg, (sel & 1u) ? target : 1u, 1u, seq, phi, q, adapt);
            uint16_t len = mavlink_msg_to_send_buffer(buf, &msg);
            if ((sel & 2u) != 0u && len > 0u) {
                buf[fz_u8(&r) % len] ^= fz_u8(&r);   /* corrupt one byte */
            }
            (void)fcu_gcs_rx(buf, len);
        } else {
            steps(1u + (sel & 0x0Fu), &t_us);
        }
    }
    steps(1u, &t_us);
    return 0;
}

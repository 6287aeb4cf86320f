/* crmgen SIL flight computer, CAN: frame checks (identifier, length, CRC-8, rolling counter), decoding into
 * the sample being assembled, the step on a complete sample set, servo command frames. The codec is generated
 * by cantools from sil/can/ghv.dbc (build/sil/can/ghv.h). */
#include "fcu_internal.h"

#include <math.h>
#include <string.h>

#include "ghv.h"

/* Sensor groups of a sample set: the bits of IMU_TIME.VALID (fcu.h). */
#define GRP_RATES FCU_VALID_RATES
#define GRP_ATT FCU_VALID_ATT
#define GRP_ACC FCU_VALID_ACC
#define GRP_AIR FCU_VALID_AIR
#define GRP_CONTROL (GRP_RATES | GRP_ATT) /* what the controllers need every step */

void fcu_can_init(void)
{
    fcu_set_nan(fcu_state.sample, FCU_N_SIG);
    for (uint32_t i = 0u; i < RX_N; i++) {
        fcu_state.rx_last_counter[i] = -1;
    }
}

uint8_t fcu_crc8(uint32_t id, const uint8_t *data)
{
    uint8_t crc = 0xFFu;
    uint8_t bytes[9];
    bytes[0] = (uint8_t)(id & 0xFFu);
    bytes[1] = (uint8_t)((id >> 8) & 0xFFu);
    memcpy(&bytes[2], data, 7u);
    for (uint32_t i = 0u; i < 9u; i++) {
        crc ^= bytes[i];
        for (uint32_t b = 0u; b < 8u; b++) {
            crc = (uint8_t)(((crc & 0x80u) != 0u) ? ((uint32_t)(crc << 1) ^ 0x1Du) : (uint32_t)(crc << 1));
        }
    }
    return (uint8_t)(crc ^ 0xFFu);
}

/* ---- servo commands ---- */

/* Returns 1 if queued. */
static int can_queue(uint32_t id, const uint8_t data[8])
{
    if (fcu_state.can_txq_len >= CAN_TXQ) {
        /* the bus node did not drain the queue since the last step */
        fcu_count_add(&fcu_state.status.counters.can_tx_dropped, 1u);
        return 0;
    }
    fcu_can_frame_t *f = &fcu_state.can_txq[(fcu_state.can_txq_head + fcu_state.can_txq_len) % CAN_TXQ];
    f->id = id;
    f->len = 8u;
    memcpy(f->data, data, 8u);
    f->data[7] = fcu_crc8(id, f->data);
    fcu_state.can_txq_len++;
    fcu_count_add(&fcu_state.status.counters.can_tx, 1u);
    return 1;
}

int fcu_can_tx(fcu_can_frame_t *f)
{
    if (fcu_state.can_txq_len == 0u) {
        return 0;
    }
    *f = fcu_state.can_txq[fcu_state.can_txq_head];
    fcu_state.can_txq_head = (fcu_state.can_txq_head + 1u) % CAN_TXQ;
    fcu_state.can_txq_len--;
    return 1;
}

/* The flight code never emits NaN or a command beyond the design's travel (its contract), which the design's
 * CAN database encodes (fcu_axes_can_cmd_max_deg); the clamp and the NaN check keep the float-to-int16
 * conversion defined whatever arrives (NaN sends 0, with ENABLE 0: servo holds). */
static float cmd_clamp(float deg, float max_deg, uint8_t *enable)
{
    if (!(deg == deg)) {
        *enable = 0u;
        return 0.0f;
    }
    return (deg > max_deg) ? max_deg : ((deg < -max_deg) ? -max_deg : deg);
}

void fcu_can_send_commands(void)
{
    uint8_t d[8];
    uint8_t en[FCU_N_SURF] = { 1u, 1u, 1u };
    float cmd_deg[FCU_N_SURF];
    for (uint32_t i = 0u; i < FCU_N_SURF; i++) {
        cmd_deg[i] = cmd_clamp(fcu_state.status.u_cmd_deg[i], fcu_axes_can_cmd_max_deg[i], &en[i]);
    }
    struct ghv_srv_cmd_elev_t e = { ghv_srv_cmd_elev_cmd_encode(cmd_deg[FCU_SURF_ELEV]), en[FCU_SURF_ELEV],
                                    fcu_state.cmd_tx_counter[0], 0u };
    int queued[FCU_N_SURF];
    (void)ghv_srv_cmd_elev_pack(d, &e, sizeof d);
    queued[FCU_SURF_ELEV] = can_queue(GHV_SRV_CMD_ELEV_FRAME_ID, d);
    struct ghv_srv_cmd_ail_t a = { ghv_srv_cmd_ail_cmd_encode(cmd_deg[FCU_SURF_AIL]), en[FCU_SURF_AIL],
                                   fcu_state.cmd_tx_counter[1], 0u };
    (void)ghv_srv_cmd_ail_pack(d, &a, sizeof d);
    queued[FCU_SURF_AIL] = can_queue(GHV_SRV_CMD_AIL_FRAME_ID, d);
    struct ghv_srv_cmd_rud_t r = { ghv_srv_cmd_rud_cmd_encode(cmd_deg[FCU_SURF_RUD]), en[FCU_SURF_RUD],
                                   fcu_state.cmd_tx_counter[2], 0u };
    (void)ghv_srv_cmd_rud_pack(d, &r, sizeof d);
    queued[FCU_SURF_RUD] = can_queue(GHV_SRV_CMD_RUD_FRAME_ID, d);
    for (uint32_t i = 0u; i < FCU_N_SURF; i++) {
        fcu_state.cmd_tx_counter[i] = (uint8_t)((fcu_state.cmd_tx_counter[i] + 1u) & 0x0Fu);
        /* what the servo follows from now: this command if it went out enabled; with ENABLE 0 it holds a
         * position the FCU does not know, so the monitor waits for the next enabled command */
        if (queued[i] != 0) {
            fcu_state.cmd_sent_deg[i] = cmd_deg[i];
            fcu_state.cmd_sent[i] = en[i];
        }
    }
}

/* Rolling counter: a repeat is stale data (rejected), a jump means frames were lost (accepted, counted). */
static int check_counter(uint32_t slot, uint8_t counter)
{
    int16_t last = fcu_state.rx_last_counter[slot];
    fcu_state.rx_last_counter[slot] = (int16_t)counter;
    if (last < 0) {
        return 0;
    }
    if ((uint8_t)counter == (uint8_t)last) {
        return -1;
    }
    if ((uint8_t)counter != (uint8_t)(((uint32_t)last + 1u) & 0x0Fu)) {
        fcu_count_add(&fcu_state.status.counters.can_skipped, 1u);
    }
    return 0;
}

static int reject(int why)
{
    fcu_count_add(&fcu_state.status.counters.can_rejected, 1u);
    switch (why) {
    case FCU_RX_BAD_ID: fcu_count_add(&fcu_state.status.counters.can_bad_id, 1u); break;
    case FCU_RX_BAD_LEN: fcu_count_add(&fcu_state.status.counters.can_bad_len, 1u); break;
    case FCU_RX_BAD_CRC: fcu_count_add(&fcu_state.status.counters.can_bad_crc, 1u); break;
    default: fcu_count_add(&fcu_state.status.counters.can_repeated, 1u); break;
    }
    return why;
}

static int slot_of(uint32_t id)
{
    switch (id) {
    case GHV_IMU_RATES_FRAME_ID: return RX_IMU_RATES;
    case GHV_IMU_ATT_FRAME_ID: return RX_IMU_ATT;
    case GHV_IMU_ACC_FRAME_ID: return RX_IMU_ACC;
    case GHV_ADS_AIR_FRAME_ID: return RX_ADS_AIR;
    case GHV_IMU_TIME_FRAME_ID: return RX_IMU_TIME;
    case GHV_SRV_FB_ELEV_FRAME_ID: return RX_FB_ELEV;
    case GHV_SRV_FB_AIL_FRAME_ID: return RX_FB_AIL;
    case GHV_SRV_FB_RUD_FRAME_ID: return RX_FB_RUD;
    default: return -1;
    }
}

int fcu_can_rx(uint32_t id, const uint8_t *data, uint8_t len)
{
    int slot = slot_of(id);
    if (slot < 0) {
        return reject(FCU_RX_BAD_ID);
    }
    if (len != 8u) {
        return reject(FCU_RX_BAD_LEN);
    }
    if (fcu_crc8(id, data) != data[7]) {
        return reject(FCU_RX_BAD_CRC);
    }
    /* every frame of the DBC keeps COUNTER in bits 48-51 (checked against the DBC by sil/build.py) */
    if (check_counter((uint32_t)slot, (uint8_t)(data[6] & 0x0Fu)) != 0) {
        return reject(FCU_RX_REPEATED);
    }
    fcu_count_add(&fcu_state.status.counters.can_rx, 1u);
    float *const p = fcu_state.sample;
    switch (slot) {
    case RX_IMU_RATES: {
        struct ghv_imu_rates_t m;
        (void)ghv_imu_rates_unpack(&m, data, len);
        p[FCU_SIG_P] = ghv_imu_rates_p_decode(m.p);
        p[FCU_SIG_Q] = ghv_imu_rates_q_decode(m.q);
        p[FCU_SIG_R] = ghv_imu_rates_r_decode(m.r);
        fcu_state.sample_groups |= GRP_RATES;
        break;
    }
    case RX_IMU_ATT: {
        struct ghv_imu_att_t m;
        (void)ghv_imu_att_unpack(&m, data, len);
        p[FCU_SIG_PHI] = ghv_imu_att_phi_decode(m.phi);
        p[FCU_SIG_THETA] = ghv_imu_att_theta_decode(m.theta);
        p[FCU_SIG_PSI] = ghv_imu_att_psi_decode(m.psi);
        fcu_state.sample_groups |= GRP_ATT;
        break;
    }
    case RX_IMU_ACC: {
        struct ghv_imu_acc_t m;
        (void)ghv_imu_acc_unpack(&m, data, len);
        p[FCU_SIG_AX] = ghv_imu_acc_ax_decode(m.ax);
        p[FCU_SIG_AY] = ghv_imu_acc_ay_decode(m.ay);
        p[FCU_SIG_AZ] = ghv_imu_acc_az_decode(m.az);
        fcu_state.sample_groups |= GRP_ACC;
        break;
    }
    case RX_ADS_AIR: {
        struct ghv_ads_air_t m;
        (void)ghv_ads_air_unpack(&m, data, len);
        p[FCU_SIG_ALPHA] = ghv_ads_air_alpha_decode(m.alpha);
        p[FCU_SIG_BETA] = ghv_ads_air_beta_decode(m.beta);
        p[FCU_SIG_MACH] = ghv_ads_air_mach_decode(m.mach);
        fcu_state.sample_groups |= GRP_AIR;
        break;
    }
    case RX_FB_ELEV: {
        struct ghv_srv_fb_elev_t m;
        (void)ghv_srv_fb_elev_unpack(&m, data, len);
        fcu_state.status.surf_pos_deg[FCU_SURF_ELEV] = ghv_srv_fb_elev_pos_decode(m.pos);
        fcu_surface_check(FCU_SURF_ELEV, fcu_state.status.surf_pos_deg[FCU_SURF_ELEV]);
        break;
    }
    case RX_FB_AIL: {
        struct ghv_srv_fb_ail_t m;
        (void)ghv_srv_fb_ail_unpack(&m, data, len);
        fcu_state.status.surf_pos_deg[FCU_SURF_AIL] = ghv_srv_fb_ail_pos_decode(m.pos);
        fcu_surface_check(FCU_SURF_AIL, fcu_state.status.surf_pos_deg[FCU_SURF_AIL]);
        break;
    }
    case RX_FB_RUD: {
        struct ghv_srv_fb_rud_t m;
        (void)ghv_srv_fb_rud_unpack(&m, data, len);
        fcu_state.status.surf_pos_deg[FCU_SURF_RUD] = ghv_srv_fb_rud_pos_decode(m.pos);
        fcu_surface_check(FCU_SURF_RUD, fcu_state.status.surf_pos_deg[FCU_SURF_RUD]);
        break;
    }
    default: { /* RX_IMU_TIME: the sample set is complete, step on it */
        struct ghv_imu_time_t m;
        (void)ghv_imu_time_unpack(&m, data, len);
        const uint64_t t_us = fcu_time_unwrap_us(m.time_us);
        if (fcu_time_accept(t_us) == 0) {
            fcu_state.sample_groups = 0u; /* the set belongs to a time already stepped on: not stepped again */
            return FCU_RX_OK;
        }
        /* a group the sensor itself flags invalid counts as missing, whatever its frame said */
        const uint32_t received = fcu_state.sample_groups;
        fcu_state.sample_groups &= (uint32_t)m.valid;
        if ((fcu_state.sample_groups & GRP_CONTROL) != GRP_CONTROL) {
            fcu_count_add(&fcu_state.status.counters.stale, 1u);
        }
        /* groups sent at a lower rate keep their last value; the control groups must be fresh */
        if ((fcu_state.sample_groups & GRP_RATES) == 0u) {
            fcu_set_nan(&p[FCU_SIG_P], 3u);
        }
        if ((fcu_state.sample_groups & GRP_ATT) == 0u) {
            fcu_set_nan(&p[FCU_SIG_PHI], 3u);
        }
        if (((received & GRP_ACC) != 0u) && ((fcu_state.sample_groups & GRP_ACC) == 0u)) {
            fcu_set_nan(&p[FCU_SIG_AX], 3u);
        }
        if (((received & GRP_AIR) != 0u) && ((fcu_state.sample_groups & GRP_AIR) == 0u)) {
            fcu_set_nan(&p[FCU_SIG_ALPHA], 3u);
        }
        fcu_step(t_us, p);
        fcu_state.sample_groups = 0u;
        return FCU_RX_STEPPED;
    }
    }
    return FCU_RX_OK;
}


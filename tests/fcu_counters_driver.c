/* Drives every counter of the SIL's FCU (sil/fcu) through its real code path, from a start value given on the
 * command line, and prints each counter afterwards: `name value`, one a line, in fcu_counters_t order.
 *
 *     fcu_counters_driver START     START: every counter is set to this (0 .. 4294967295) after fcu_init
 *
 * The events, in order: three sample sets over CAN (steps, servo commands until their queue overflows),
 * surface feedback far from the command on every surface, a repeated, an unknown, a short and a corrupted
 * frame, a rolling-counter jump, a repeated and a far later time stamp with a missing sensor group, the
 * watchdog through a late sample and a sensor loss, and on both ground links a refused set-point, a refused
 * command, a packet with a bad checksum and requests until the link's queue overflows, then, with a signing
 * key on the link, an unsigned message, one signed with another key and a replayed one. Built by
 * tests/test_sil_fcu_counters.py against libfcu.so. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fcu_internal.h"

#define COUNTERS(X) \
    X(steps) X(can_rx) X(can_tx) X(can_rejected) X(can_bad_id) X(can_bad_len) X(can_bad_crc) X(can_repeated) \
    X(can_skipped) X(gcs_rx) X(gcs_tx) X(gcs_dropped) X(gcs_bad_setpoint) X(hil_rx) X(hil_tx) X(stale) \
    X(faults_lon) X(faults_lat) X(can_tx_dropped) X(trim_refused) X(gcs_parse_errors) X(time_stale) \
    X(time_gap) X(sample_missed) X(sample_late) X(sensor_lost) X(surf_fault_elev) X(surf_fault_ail) \
    X(surf_fault_rud) X(gcs_bad_command) X(gcs_kernel_dropped) X(gcs_unsigned) X(gcs_bad_signature) \
    X(gcs_replay) X(gcs_out_rx) X(gcs_out_tx) X(gcs_out_dropped) X(gcs_out_parse_errors) X(gcs_out_bad_setpoint) \
    X(gcs_out_bad_command) X(gcs_out_kernel_dropped) X(gcs_out_unsigned) X(gcs_out_bad_signature) \
    X(gcs_out_replay)

enum { ID_IMU_RATES = 256, ID_IMU_ATT = 257, ID_IMU_TIME = 271, ID_FB_ELEV = 640, ID_FB_AIL = 641,
       ID_FB_RUD = 642 };

static uint8_t ctr[1024];   /* next rolling counter per identifier */

/* Sends a frame with the next rolling counter of id (repeat: the last one again), its CRC set. */
static int send(uint32_t id, uint8_t data[8], int repeat)
{
    if (repeat != 0) {
        ctr[id] = (uint8_t)((ctr[id] + 15u) & 0x0Fu);
    }
    data[6] = (uint8_t)((data[6] & 0xF0u) | ctr[id]);
    data[7] = fcu_crc8(id, data);
    ctr[id] = (uint8_t)((ctr[id] + 1u) & 0x0Fu);
    return fcu_can_rx(id, data, 8u);
}

static void sample_set(uint32_t t_us, uint8_t valid)
{
    uint8_t d[8] = { 0 };
    (void)send(ID_IMU_RATES, d, 0);
    memset(d, 0, sizeof d);
    (void)send(ID_IMU_ATT, d, 0);
    uint8_t t[8] = { (uint8_t)t_us, (uint8_t)(t_us >> 8), (uint8_t)(t_us >> 16), (uint8_t)(t_us >> 24), valid,
                     0u, 0u, 0u };
    (void)send(ID_IMU_TIME, t, 0);
}

static void mav_send(uint32_t link, const mavlink_message_t *msg, int corrupt)
{
    uint8_t buf[MAVLINK_MAX_PACKET_LEN];
    const uint16_t n = mavlink_msg_to_send_buffer(buf, msg);
    if (corrupt != 0) {
        buf[n - 1u] ^= 0x55u;   /* checksum */
    }
    (void)fcu_gcs_link_rx(link, buf, n);
}

static void ground(uint32_t link)
{
    mavlink_message_t msg;
    const uint8_t chan = (uint8_t)MAVLINK_COMM_3;
    (void)mavlink_msg_crm_setpoint_pack_chan(255u, 190u, chan, &msg, FCU_SYSID, FCU_COMPID, 1u, (float)NAN,
                                             0.0f, 0u);
    mav_send(link, &msg, 0);                                                    /* refused set-point */
    (void)mavlink_msg_command_long_pack_chan(255u, 190u, chan, &msg, FCU_SYSID, FCU_COMPID,
                                             MAV_CMD_COMPONENT_ARM_DISARM, 0u, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f,
                                             0.0f, 0.0f);
    mav_send(link, &msg, 0);                                                    /* disarm: refused */
    mav_send(link, &msg, 1);                                                    /* bad checksum */
    (void)mavlink_msg_command_long_pack_chan(255u, 190u, chan, &msg, FCU_SYSID, FCU_COMPID,
                                             MAV_CMD_REQUEST_MESSAGE, 0u, (float)MAVLINK_MSG_ID_HEARTBEAT, 0.0f,
                                             0.0f, 0.0f, 0.0f, 0.0f, 0.0f);
    for (uint32_t i = 0u; i < 2u * GCS_TXQ; i++) {
        mav_send(link, &msg, 0);                                                /* never drained: overflows */
    }
}

/* Signing on `link`: an unsigned HEARTBEAT, one signed with another key, one signed with the key twice (the
 * second a replay); signed on MAVLink channel 1, which libfcu does not use, then signing off again. */
static void ground_signed(uint32_t link)
{
    static const uint8_t key[32] = { 1u, 2u, 3u };
    static const uint8_t other[32] = { 9u };
    mavlink_signing_t sg;
    mavlink_message_t msg;
    mavlink_status_t *st = mavlink_get_channel_status(MAVLINK_COMM_1);
    (void)fcu_gcs_link_set_key(link, key, 0u);
    (void)mavlink_msg_heartbeat_pack_chan(255u, 190u, MAVLINK_COMM_3, &msg, 6u, 8u, 0u, 0u, 0u);
    mav_send(link, &msg, 0);                                                    /* unsigned */
    memset(&sg, 0, sizeof sg);
    sg.flags = (uint8_t)MAVLINK_SIGNING_FLAG_SIGN_OUTGOING;
    sg.timestamp = 1000000u;
    memcpy(sg.secret_key, other, sizeof other);
    st->signing = &sg;
    (void)mavlink_msg_heartbeat_pack_chan(255u, 190u, MAVLINK_COMM_1, &msg, 6u, 8u, 0u, 0u, 0u);
    mav_send(link, &msg, 0);                                                    /* another key */
    memcpy(sg.secret_key, key, sizeof key);
    (void)mavlink_msg_heartbeat_pack_chan(255u, 190u, MAVLINK_COMM_1, &msg, 6u, 8u, 0u, 0u, 0u);
    mav_send(link, &msg, 0);                                                    /* taken */
    mav_send(link, &msg, 0);                                                    /* the same again: replay */
    st->signing = NULL;
    (void)fcu_gcs_link_set_key(link, NULL, 0u);
}

int main(int argc, char **argv)
{
    if (argc != 2) {
        fprintf(stderr, "usage: %s START\n", argv[0]);
        return 2;
    }
    const unsigned long long start = strtoull(argv[1], NULL, 10);
    fcu_config_t cfg;
    memset(&cfg, 0, sizeof cfg);
    for (uint32_t i = 0u; i < FCU_N_SURF; i++) {
        cfg.surf_limit_deg[i] = 30.0f;
    }
    (void)fcu_init(&cfg);
    fcu_gcs_link_enable(1u, 1);
    fcu_counters_t *const c = &fcu_state.status.counters;
#define SET(name) c->name = (uint32_t)start;
    COUNTERS(SET)

    const uint32_t p = fcu_axes_period_us;
    uint32_t t = 1000000u;
    for (uint32_t k = 0u; k < 3u; k++) {   /* 9 command frames, never drained: the queue holds 8 */
        sample_set(t, 0xFFu);
        t += p;
    }
    const uint32_t fb[FCU_N_SURF] = { ID_FB_ELEV, ID_FB_AIL, ID_FB_RUD };
    for (uint32_t k = 0u; k < FCU_SURF_FAULT_SAMPLES + 1u; k++) {
        for (uint32_t i = 0u; i < FCU_N_SURF; i++) {
            const float cmd = fcu_state.cmd_sent_deg[i];
            const float pos = (cmd > 0.0f) ? (cmd - 4.0f * FCU_SURF_BAND_deg) : (cmd + 4.0f * FCU_SURF_BAND_deg);
            const int16_t raw = (int16_t)(pos * 1000.0f);
            uint8_t d[8] = { (uint8_t)((uint16_t)raw & 0xFFu), (uint8_t)((uint16_t)raw >> 8), 0u, 0u, 0u, 0u, 0u, 0u };
            (void)send(fb[i], d, 0);
        }
    }
    uint8_t d[8] = { 0 };
    (void)send(ID_IMU_RATES, d, 0);
    memset(d, 0, sizeof d);
    (void)send(ID_IMU_RATES, d, 1);      /* repeated */
    memset(d, 0, sizeof d);
    (void)fcu_can_rx(0x7FFu, d, 8u);     /* unknown identifier */
    (void)fcu_can_rx(ID_IMU_RATES, d, 7u);   /* short */
    memset(d, 0, sizeof d);
    d[6] = (uint8_t)ctr[ID_IMU_RATES];
    d[7] = (uint8_t)(fcu_crc8(ID_IMU_RATES, d) ^ 1u);
    (void)fcu_can_rx(ID_IMU_RATES, d, 8u);   /* corrupted */
    ctr[ID_IMU_ATT] = (uint8_t)((ctr[ID_IMU_ATT] + 3u) & 0x0Fu);   /* frames lost upstream */
    sample_set(t - p, 0xFFu);            /* the last time again: stale */
    t += 5u * p;
    sample_set(t, 0x00u);                /* 5 periods skipped, every group flagged invalid */
    fcu_tick((uint64_t)t + p);           /* the sample is a period old: late */
    for (uint32_t k = 2u; k < FCU_SENSOR_LOST_PERIODS + 4u; k++) {
        fcu_tick((uint64_t)t + (uint64_t)k * p);   /* no sample: missed, then lost */
    }
    ground(0u);
    ground(1u);
    ground_signed(0u);
    ground_signed(1u);

#define PRINT(name) printf(#name " %lu\n", (unsigned long)c->name);
    COUNTERS(PRINT)
    return 0;
}

/* libFuzzer harness: the FCU's ground link as UDP gives it, a sequence of datagrams (not single packets), so
 * that state carried from one datagram into the next is found. The input is a sequence of chunks, each one
 * datagram or a run of steps; a chunk's first byte selects: raw bytes (garbage, a cut or corrupted packet), a
 * probe (a valid COMMAND_LONG MAV_CMD_REQUEST_MESSAGE alone in its datagram), a valid packet followed by the
 * first bytes of another (a datagram that ends inside a packet), or steps on a nominal sample.
 * Checks: a probe is always one message parsed and answered by exactly one COMMAND_ACK, whatever came in the
 * datagrams before it; the parse-error counter never goes back; fuzz_fcu.h after every step. */
#include "fuzz_fcu.h"

#include "crmgen/mavlink.h"

static uint32_t parse_errors_last;

static void check_counters(void)
{
    fcu_status_t st;
    fcu_get_status(&st);
    FZ_CHECK(st.counters.gcs_parse_errors >= parse_errors_last, "gcs_parse_errors went back");
    parse_errors_last = st.counters.gcs_parse_errors;
}

/* COMMAND_ACKs in what the FCU queued on link 0 (parsed on the harness' own channel, one per datagram). */
static unsigned drain_acks(void)
{
    unsigned acks = 0u;
    uint8_t buf[MAVLINK_MAX_PACKET_LEN];
    size_t n;
    while ((n = fcu_gcs_tx(buf, sizeof buf)) > 0u) {
        mavlink_message_t m;
        mavlink_status_t s;
        for (size_t i = 0u; i < n; ++i) {
            if (mavlink_parse_char(MAVLINK_COMM_1, buf[i], &m, &s) == MAVLINK_FRAMING_OK
                && m.msgid == MAVLINK_MSG_ID_COMMAND_ACK) {
                acks++;
            }
        }
    }
    return acks;
}

/* The probe, packed on the harness' own channel (its own packet sequence; the FCU's are 0, 2 and 3). */
static uint16_t probe_packet(uint8_t buf[MAVLINK_MAX_PACKET_LEN])
{
    mavlink_message_t msg;
    (void)mavlink_msg_command_long_pack_chan(255u, 230u, MAVLINK_COMM_1, &msg, 1u, 1u, MAV_CMD_REQUEST_MESSAGE, 0u,
                                             (float)MAVLINK_MSG_ID_HEARTBEAT, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f);
    return mavlink_msg_to_send_buffer(buf, &msg);
}

static void steps(unsigned n, uint64_t *t_us)
{
    float sig[FCU_N_SIG];
    memset(sig, 0, sizeof sig);
    for (unsigned k = 0u; k < n; ++k) {
        *t_us += 2500u;
        fcu_step_sample(*t_us, sig);
        (void)drain_acks();
        fz_fcu_check();
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    fz_reader_t r = { data, size, 0u };
    uint64_t t_us = 0u;
    fz_fcu_init();
    memset(mavlink_get_channel_status(MAVLINK_COMM_1), 0, sizeof(mavlink_status_t));
    parse_errors_last = 0u;
    while (fz_more(&r)) {
        const uint8_t sel = fz_u8(&r);
        uint8_t buf[2u * MAVLINK_MAX_PACKET_LEN];
        if (sel < 0x80u) {
            size_t n = 0u;
            while ((n <= sel) && fz_more(&r)) {
                buf[n++] = fz_u8(&r);
            }
            (void)fcu_gcs_rx(buf, n);
        } else if (sel < 0xA0u) {
            (void)drain_acks();
            const uint16_t len = probe_packet(buf);
            const uint32_t got = fcu_gcs_rx(buf, len);
            FZ_CHECK(got == 1u, "a valid request alone in its datagram parsed as %u messages", (unsigned)got);
            const unsigned acks = drain_acks();
            FZ_CHECK(acks == 1u, "a valid request alone in its datagram answered by %u COMMAND_ACKs", acks);
        } else if (sel < 0xC0u) {
            /* a valid packet, then the first (sel & 0x1F) + 1 bytes of another, in one datagram */
            const uint16_t len = probe_packet(buf);
            const uint16_t cut = (uint16_t)((sel & 0x1Fu) + 1u);
            (void)probe_packet(&buf[len]);
            (void)fcu_gcs_rx(buf, (size_t)len + ((cut < len) ? cut : (uint16_t)(len - 1u)));
        } else {
            steps(1u + (sel & 0x0Fu), &t_us);
        }
        check_counters();
    }
    steps(1u, &t_us);
    return 0;
}

/* libFuzzer harness: the FCU's ground link as UDP gives it, a sequence of datagrams (not single packets), so
 * that state carried from one datagram into the next is found. The input's first byte chooses whether link 0
 * has a MAVLink 2 signing key (bit 0 set: fcu_gcs_link_set_key with the harness' key); the rest is a sequence
 * of chunks, each one datagram or a run of steps; a chunk's first byte selects: raw bytes (garbage, a cut or
 * corrupted packet), a probe (a valid COMMAND_LONG MAV_CMD_REQUEST_MESSAGE alone in its datagram, signed with
 * the key when there is one), a valid packet followed by the first bytes of another (a datagram that ends
 * inside a packet), steps on a nominal sample, or a probe the keyed link must refuse (unsigned, signed with
 * another key, the last signed probe's bytes again, a new stream's time stamp far older than the link's).
 * Checks: a probe is always one message parsed and answered by exactly one COMMAND_ACK, whatever came in the
 * datagrams before it; with a key, a probe to refuse is never answered and counts once in its own counter
 * (without a key it is answered like any probe), and everything the FCU sends verifies with the key (the
 * harness' own signature check and stream table); no counter goes back; fuzz_fcu.h after every step. */
#include "fuzz_fcu.h"

#include "crmgen/mavlink.h"

static const uint8_t fz_key[32] = { 0x5au, 0x17u, 0xc3u, 0x08u, 0x91u, 0x2eu, 0x66u, 0xf0u,
                                    0x0du, 0xb4u, 0x7au, 0x39u, 0xe2u, 0x45u, 0x8cu, 0x13u,
                                    0x27u, 0x9fu, 0x50u, 0xaeu, 0x6bu, 0xd1u, 0x04u, 0x78u,
                                    0xc9u, 0x3au, 0xf5u, 0x62u, 0x1eu, 0x8bu, 0xb7u, 0x4cu };

static uint32_t parse_errors_last, unsigned_last, badsig_last, replay_last;
static int keyed;
/* the harness' sending side: signed (fz_key), signed with another key, unsigned */
static mavlink_signing_t sign_good, sign_other;
static mavlink_status_t tx_good, tx_other, tx_plain;
/* the harness' receiving side: its own parser, checking the FCU's signatures when keyed */
static mavlink_signing_t rx_signing;
static mavlink_signing_streams_t rx_streams;
static mavlink_message_t rx_buf, rx_msg;
static mavlink_status_t rx_status;
static uint8_t last_signed[MAVLINK_MAX_PACKET_LEN];
static uint16_t last_signed_len;

static void check_counters(void)
{
    fcu_status_t st;
    fcu_get_status(&st);
    const fcu_counters_t *c = &st.counters;
    FZ_CHECK(c->gcs_parse_errors >= parse_errors_last, "gcs_parse_errors went back");
    FZ_CHECK(c->gcs_unsigned >= unsigned_last && c->gcs_bad_signature >= badsig_last && c->gcs_replay >= replay_last,
             "a signing refusal counter went back");
    FZ_CHECK(keyed || (c->gcs_unsigned == 0u && c->gcs_bad_signature == 0u && c->gcs_replay == 0u),
             "a signing refusal counted without a key");
    parse_errors_last = c->gcs_parse_errors;
    unsigned_last = c->gcs_unsigned;
    badsig_last = c->gcs_bad_signature;
    replay_last = c->gcs_replay;
}

/* COMMAND_ACKs in what the FCU queued on link 0, parsed one datagram at a time by the harness' own parser;
 * keyed, every packet must carry a good signature of fz_key and a time stamp newer than the last. */
static unsigned drain_acks(void)
{
    unsigned acks = 0u;
    uint8_t buf[MAVLINK_MAX_PACKET_LEN];
    size_t n;
    while ((n = fcu_gcs_tx(buf, sizeof buf)) > 0u) {
        unsigned framed = 0u;
        for (size_t i = 0u; i < n; ++i) {
            mavlink_status_t s;
            const uint8_t r = mavlink_frame_char_buffer(&rx_buf, &rx_status, buf[i], &rx_msg, &s);
            FZ_CHECK(r != MAVLINK_FRAMING_BAD_SIGNATURE, "the FCU sent a packet that does not verify with the key "
                     "(signing status %d)", (int)rx_signing.last_status);
            FZ_CHECK(r != MAVLINK_FRAMING_BAD_CRC, "the FCU sent a packet with a bad CRC");
            if (r == MAVLINK_FRAMING_OK) {
                framed++;
                FZ_CHECK(!keyed || (rx_msg.incompat_flags & MAVLINK_IFLAG_SIGNED) != 0u, "keyed, an unsigned packet");
                FZ_CHECK(keyed || (rx_msg.incompat_flags & MAVLINK_IFLAG_SIGNED) == 0u, "no key, a signed packet");
                if (rx_msg.msgid == MAVLINK_MSG_ID_COMMAND_ACK) {
                    acks++;
                }
            }
        }
        FZ_CHECK(framed == 1u, "a datagram of the FCU held %u whole packets", framed);
    }
    return acks;
}

/* The probe, packed with the sending side `tx` (its own packet sequence and signing state). */
static uint16_t probe_packet(mavlink_status_t *tx, uint8_t compid, uint8_t buf[MAVLINK_MAX_PACKET_LEN])
{
    mavlink_message_t msg;
    (void)mavlink_msg_command_long_pack_status(255u, compid, tx, &msg, 1u, 1u, MAV_CMD_REQUEST_MESSAGE, 0u,
                                               (float)MAVLINK_MSG_ID_HEARTBEAT, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f);
    return mavlink_msg_to_send_buffer(buf, &msg);
}

/* The probe a link without a key answers and a keyed one does not: which (0..3) and the counter it counts in. */
static void refused_probe(unsigned which)
{
    uint8_t buf[MAVLINK_MAX_PACKET_LEN];
    uint16_t len;
    fcu_status_t st;
    fcu_get_status(&st);
    const fcu_counters_t before = st.counters;
    uint32_t expect_u = 0u, expect_b = 0u, expect_r = 0u;
    if (which == 0u) {
        len = probe_packet(&tx_plain, 230u, buf);
        expect_u = 1u;
    } else if (which == 1u) {
        sign_other.timestamp = sign_good.timestamp + 1u;
        len = probe_packet(&tx_other, 230u, buf);
        expect_b = 1u;
    } else if ((which == 2u) && (last_signed_len > 0u)) {
        memcpy(buf, last_signed, last_signed_len);
        len = last_signed_len;
        expect_r = 1u;
    } else {
        /* a new stream (component 231, never taken: refused streams are not recorded) stamped far back */
        const uint64_t t = sign_good.timestamp;
        sign_good.timestamp = 1u;
        len = probe_packet(&tx_good, 231u, buf);
        sign_good.timestamp = t;
        expect_r = 1u;
    }
    (void)drain_acks();
    const uint32_t got = fcu_gcs_rx(buf, len);
    const unsigned acks = drain_acks();
    fcu_get_status(&st);
    const fcu_counters_t *c = &st.counters;
    if (keyed) {
        /* the old new stream is refused only once the link's own time stamp is a minute ahead of it */
        const int must_refuse = (which < 2u) || ((which == 2u) && (last_signed_len > 0u))
                                  || (rx_signing.timestamp > 6000001u);
        if (must_refuse) {
            FZ_CHECK(got == 0u && acks == 0u, "keyed, refused probe %u parsed as %u, answered %u times", which,
                     (unsigned)got, acks);
            FZ_CHECK(c->gcs_unsigned == before.gcs_unsigned + expect_u
                     && c->gcs_bad_signature == before.gcs_bad_signature + expect_b
                     && c->gcs_replay == before.gcs_replay + expect_r,
                     "keyed, refused probe %u counted wrongly", which);
        }
    } else {
        FZ_CHECK(got == 1u && acks == 1u, "no key, probe %u parsed as %u, answered %u times", which, (unsigned)got,
                 acks);
    }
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

static void harness_init(void)
{
    memset(&sign_good, 0, sizeof sign_good);
    memset(&sign_other, 0, sizeof sign_other);
    memset(&tx_good, 0, sizeof tx_good);
    memset(&tx_other, 0, sizeof tx_other);
    memset(&tx_plain, 0, sizeof tx_plain);
    memset(&rx_signing, 0, sizeof rx_signing);
    memset(&rx_streams, 0, sizeof rx_streams);
    memset(&rx_status, 0, sizeof rx_status);
    memcpy(sign_good.secret_key, fz_key, sizeof fz_key);
    memcpy(sign_other.secret_key, fz_key, sizeof fz_key);
    sign_other.secret_key[0] ^= 0x01u;
    sign_good.flags = sign_other.flags = (uint8_t)MAVLINK_SIGNING_FLAG_SIGN_OUTGOING;
    sign_good.link_id = sign_other.link_id = 9u;
    sign_good.timestamp = 1000000000u;    /* the harness' own clock, 10 us units */
    tx_good.signing = &sign_good;
    tx_other.signing = &sign_other;
    memcpy(rx_signing.secret_key, fz_key, sizeof fz_key);
    if (keyed) {
        rx_status.signing = &rx_signing;
        rx_status.signing_streams = &rx_streams;
        (void)fcu_gcs_link_set_key(0u, fz_key, 0u);
    }
    last_signed_len = 0u;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    fz_reader_t r = { data, size, 0u };
    uint64_t t_us = 0u;
    fz_fcu_init();
    keyed = (int)(fz_u8(&r) & 1u);
    harness_init();
    parse_errors_last = unsigned_last = badsig_last = replay_last = 0u;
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
            const uint16_t len = probe_packet(keyed ? &tx_good : &tx_plain, 230u, buf);
            if (keyed) {
                memcpy(last_signed, buf, len);
                last_signed_len = len;
            }
            const uint32_t got = fcu_gcs_rx(buf, len);
            FZ_CHECK(got == 1u, "a valid request alone in its datagram parsed as %u messages", (unsigned)got);
            const unsigned acks = drain_acks();
            FZ_CHECK(acks == 1u, "a valid request alone in its datagram answered by %u COMMAND_ACKs", acks);
        } else if (sel < 0xC0u) {
            /* a valid packet, then the first (sel & 0x1F) + 1 bytes of another, in one datagram */
            mavlink_status_t *tx = keyed ? &tx_good : &tx_plain;
            const uint16_t len = probe_packet(tx, 230u, buf);
            const uint16_t cut = (uint16_t)((sel & 0x1Fu) + 1u);
            (void)probe_packet(tx, 230u, &buf[len]);
            (void)fcu_gcs_rx(buf, (size_t)len + ((cut < len) ? cut : (uint16_t)(len - 1u)));
        } else if (sel < 0xE0u) {
            steps(1u + (sel & 0x0Fu), &t_us);
        } else {
            refused_probe((unsigned)(sel & 0x03u));
        }
        check_counters();
    }
    steps(1u, &t_us);
    return 0;
}

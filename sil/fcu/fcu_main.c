/* crmgen SIL flight computer as a separate process: MAVLink HIL over UDP on 127.0.0.1, as PX4 SITL does.
 *
 * The simulator sends HIL_STATE_QUATERNION then HIL_SENSOR per tick; the FCU steps once on HIL_SENSOR and
 * answers HIL_ACTUATOR_CONTROLS (controls[0..2] = elevator, aileron, rudder over their limits, -1..1).
 * A COMMAND_LONG MAV_CMD_REQUEST_MESSAGE for CRM_STATUS is answered on both links with the counters
 * (the ground copy first, so that the simulator knows how many ground messages to wait for); on the HIL
 * link with ground link 1's as well when it is served (a second CRM_STATUS, link = 1).
 * The ground link (CRM_SETPOINT in; telemetry out) is a second socket. Replies go to whoever sent last.
 * With --gcs-out PORT a third socket is ground link 1, to an outside ground station listening on
 * 127.0.0.1:PORT (MAVProxy --master=udpin:127.0.0.1:PORT): the FCU sends its telemetry there and takes
 * what comes back to this socket, as ArduPilot's and PX4's SITL do.
 * The servos are commanded over HIL: no CAN command frame is queued (fcu_config_t.servo_hil).
 * The simulator owns time: after each HIL datagram the FCU's watchdog is ticked (fcu_tick) with the
 * time_usec of the newest HIL_STATE_QUATERNION or HIL_SENSOR in it, after the sample was stepped on.
 *
 * With --key-file FILE both ground links sign and take only signed messages (fcu_gcs_link_set_key): FILE
 * holds the 32-byte key as 64 hex digits (white space around them allowed); the HIL link is not signed. Link 0
 * signs with time stamps from the simulation's time alone, link 1 from the wall clock at the start on.
 *
 * Usage: fcu_sil --hil PORT --gcs PORT [--gcs-out PORT] [--u-trim E,A,R] [--y-trim V0,..,V11] [--limit E,A,R]
 *                 [--phi-cmd RAD] [--q-cmd RAD_S] [--adapt 0|1] [--key-file FILE]
 * Binds 127.0.0.1 only (PORT 0: any free port). Prints "fcu_sil ready HIL_PORT GCS_PORT" on stdout once
 * both sockets are bound. */
#define _POSIX_C_SOURCE 200809L
#define _DEFAULT_SOURCE   /* Linux's SO_RXQ_OVFL (the kernel's drop count) */
#include <arpa/inet.h>
#include <errno.h>
#include <math.h>
#include <netinet/in.h>
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include "fcu.h"
#include "crmgen/mavlink.h"

static int bound_port(int fd)
{
    struct sockaddr_in a;
    socklen_t n = sizeof a;
    if (getsockname(fd, (struct sockaddr *)&a, &n) != 0) {
        return -1;
    }
    return (int)ntohs(a.sin_port);
}

static int bind_udp(int port)
{
    int fd = socket(AF_INET, SOCK_DGRAM, 0);
    if (fd < 0) {
        return -1;
    }
    struct sockaddr_in a;
    memset(&a, 0, sizeof a);
    a.sin_family = AF_INET;
    a.sin_port = htons((uint16_t)port);
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (bind(fd, (struct sockaddr *)&a, sizeof a) != 0) {
        close(fd);
        return -1;
    }
    const int on = 1;   /* the kernel's drop count with each datagram (recv_counted) */
    (void)setsockopt(fd, SOL_SOCKET, SO_RXQ_OVFL, &on, sizeof on);
    return fd;
}

static int parse_list(const char *s, float *out, int n)
{
    char *end = NULL;
    for (int i = 0; i < n; i++) {
        out[i] = strtof(s, &end);
        if (end == s) {
            return -1;
        }
        s = end;
        if (i + 1 < n) {
            if (*s != ',') {
                return -1;
            }
            s++;
        }
    }
    return (*s == '\0') ? 0 : -1;
}

#define SIGNING_EPOCH_S 1420070400   /* MAVLink 2 signing's epoch, 2015-01-01 00:00:00 GMT, in Unix time */

/* The signing key of --key-file: 64 hex digits, white space before and after them allowed. 0, or -1. */
static int read_key(const char *path, uint8_t key[32])
{
    FILE *f = fopen(path, "r");
    if (f == NULL) {
        return -1;
    }
    char text[130];
    const size_t n = fread(text, 1u, sizeof text - 1u, f);
    const int more = (fgetc(f) != EOF);
    fclose(f);
    if (more != 0) {
        return -1;
    }
    text[n] = '\0';
    size_t i = 0u;
    while ((i < n) && ((text[i] == ' ') || (text[i] == '\t') || (text[i] == '\n') || (text[i] == '\r'))) {
        i++;
    }
    for (size_t k = 0u; k < 64u; k++, i++) {
        const char c = text[i];
        int v;
        if ((c >= '0') && (c <= '9')) {
            v = c - '0';
        } else if ((c >= 'a') && (c <= 'f')) {
            v = c - 'a' + 10;
        } else if ((c >= 'A') && (c <= 'F')) {
            v = c - 'A' + 10;
        } else {
            return -1;
        }
        key[k / 2u] = (uint8_t)(((k % 2u) == 0u) ? (v << 4) : (key[k / 2u] | v));
    }
    while ((i < n) && ((text[i] == ' ') || (text[i] == '\t') || (text[i] == '\n') || (text[i] == '\r'))) {
        i++;
    }
    return (i == n) ? 0 : -1;
}

static int usage(const char *why)
{
    fprintf(stderr, "fcu_sil: %s\n", why);
    return 2;
}

typedef struct {
    int fd;
    struct sockaddr_in peer;
    int have_peer;
    mavlink_message_t msg;
    mavlink_status_t status;
} link_t;

static void link_send(link_t *l, const uint8_t *buf, size_t n)
{
    if (l->have_peer) {
        (void)sendto(l->fd, buf, n, 0, (struct sockaddr *)&l->peer, sizeof l->peer);
    }
}

static link_t *gcs_out_link = NULL;   /* ground link 1, when --gcs-out is given */

/* One datagram of ground link `link` from l->fd into buf, its sender into l->peer; the kernel's count of the
 * datagrams it dropped on the socket (SO_RXQ_OVFL, with each datagram) told to the FCU. */
static ssize_t recv_counted(link_t *l, uint32_t link, uint8_t *buf, size_t cap)
{
    struct iovec iov = { buf, cap };
    union {
        struct cmsghdr align;
        uint8_t space[CMSG_SPACE(sizeof(uint32_t))];
    } ctl;
    struct msghdr mh;
    memset(&mh, 0, sizeof mh);
    mh.msg_name = &l->peer;
    mh.msg_namelen = sizeof l->peer;
    mh.msg_iov = &iov;
    mh.msg_iovlen = 1;
    mh.msg_control = ctl.space;
    mh.msg_controllen = sizeof ctl.space;
    const ssize_t n = recvmsg(l->fd, &mh, 0);
    if (n > 0) {
        for (struct cmsghdr *c = CMSG_FIRSTHDR(&mh); c != NULL; c = CMSG_NXTHDR(&mh, c)) {
            if ((c->cmsg_level == SOL_SOCKET) && (c->cmsg_type == SO_RXQ_OVFL)) {
                uint32_t dropped;
                memcpy(&dropped, CMSG_DATA(c), sizeof dropped);
                fcu_gcs_link_kernel_dropped(link, dropped);
            }
        }
    }
    return n;
}

/* Send what the FCU queued on both ground links. */
static void flush_gcs(link_t *gcs)
{
    uint8_t buf[MAVLINK_MAX_PACKET_LEN];
    size_t n;
    while ((n = fcu_gcs_tx(buf, sizeof buf)) > 0u) {
        link_send(gcs, buf, n);
    }
    if (gcs_out_link != NULL) {
        while ((n = fcu_gcs_link_tx(1u, buf, sizeof buf)) > 0u) {
            link_send(gcs_out_link, buf, n);
        }
    }
}

static void quat_to_euler(const float q[4], float *phi, float *theta, float *psi)
{
    /* q = [w, x, y, z], body to NED (HIL_STATE_QUATERNION convention) */
    *phi = atan2f(2.0f * (q[0] * q[1] + q[2] * q[3]), 1.0f - 2.0f * (q[1] * q[1] + q[2] * q[2]));
    float s = 2.0f * (q[0] * q[2] - q[3] * q[1]);
    s = (s > 1.0f) ? 1.0f : ((s < -1.0f) ? -1.0f : s);
    *theta = asinf(s);
    *psi = atan2f(2.0f * (q[0] * q[3] + q[1] * q[2]), 1.0f - 2.0f * (q[2] * q[2] + q[3] * q[3]));
}

/* A whole decimal integer within [lo, hi] (strtol, the whole string read), or -1: "abc", "12x" and "" are
 * refused, never read as 0. */
static int parse_int(const char *s, long lo, long hi, long *out)
{
    char *end = NULL;
    errno = 0;
    const long v = strtol(s, &end, 10);
    if ((end == s) || (*end != '\0') || (errno != 0) || (v < lo) || (v > hi)) {
        return -1;
    }
    *out = v;
    return 0;
}

/* What the command line asks for. */
typedef struct {
    long hil_port;
    long gcs_port;
    long out_port;      /* -1: no ground link 1 */
    int have_key;
    uint8_t key[32];
    fcu_config_t cfg;
} options_t;

/* The command line into o; 0, or the exit code (2) after saying why on stderr. */
static int parse_options(int argc, char **argv, options_t *o)
{
    memset(o, 0, sizeof *o);
    o->out_port = -1;
    for (int i = 0; i < FCU_N_SURF; i++) {
        o->cfg.surf_limit_deg[i] = 30.0f;
    }
    for (int i = 1; i < argc; i++) {
        const char *k = argv[i];
        if (i + 1 >= argc) {
            return usage("option without a value");
        }
        const char *v = argv[++i];
        long adapt = 0;
        if (strcmp(k, "--hil") == 0) {
            if (parse_int(v, 0, 65535, &o->hil_port) != 0) {
                return usage("--hil PORT: a whole number 0 to 65535 (0: any free port)");
            }
        } else if (strcmp(k, "--gcs") == 0) {
            if (parse_int(v, 0, 65535, &o->gcs_port) != 0) {
                return usage("--gcs PORT: a whole number 0 to 65535 (0: any free port)");
            }
        } else if (strcmp(k, "--gcs-out") == 0) {
            if (parse_int(v, 1, 65535, &o->out_port) != 0) {
                return usage("--gcs-out PORT: a whole number 1 to 65535");
            }
        } else if (strcmp(k, "--u-trim") == 0) {
            if (parse_list(v, o->cfg.u_trim_deg, FCU_N_SURF) != 0) {
                return usage("--u-trim: bad list value");
            }
        } else if (strcmp(k, "--y-trim") == 0) {
            if (parse_list(v, o->cfg.y_trim, FCU_N_SIG) != 0) {
                return usage("--y-trim: bad list value");
            }
        } else if (strcmp(k, "--limit") == 0) {
            if (parse_list(v, o->cfg.surf_limit_deg, FCU_N_SURF) != 0) {
                return usage("--limit: bad list value");
            }
        } else if (strcmp(k, "--phi-cmd") == 0) {
            if (parse_list(v, &o->cfg.phi_cmd_rad, 1) != 0) {
                return usage("--phi-cmd: bad value");
            }
        } else if (strcmp(k, "--q-cmd") == 0) {
            if (parse_list(v, &o->cfg.q_cmd_rad_s, 1) != 0) {
                return usage("--q-cmd: bad value");
            }
        } else if (strcmp(k, "--adapt") == 0) {
            if (parse_int(v, 0, 1, &adapt) != 0) {
                return usage("--adapt: 0 or 1");
            }
            o->cfg.adapt = (uint8_t)adapt;
        } else if (strcmp(k, "--key-file") == 0) {
            if (read_key(v, o->key) != 0) {
                fprintf(stderr, "fcu_sil: --key-file %s: not readable or not 64 hex digits (a 32-byte key)\n", v);
                return 2;
            }
            o->have_key = 1;
        } else {
            return usage("unknown option");
        }
    }
    o->cfg.servo_hil = 1u;
    return 0;
}

/* The three sockets: HIL, ground link 0 and, with --gcs-out, ground link 1 to its fixed peer. 0, or the exit
 * code (1) after saying why. */
static int open_links(const options_t *o, link_t *hil, link_t *gcs, link_t *gout)
{
    memset(hil, 0, sizeof *hil);
    memset(gcs, 0, sizeof *gcs);
    memset(gout, 0, sizeof *gout);
    gout->fd = -1;
    hil->fd = bind_udp((int)o->hil_port);
    gcs->fd = bind_udp((int)o->gcs_port);
    if ((hil->fd < 0) || (gcs->fd < 0)) {
        fprintf(stderr, "fcu_sil: cannot bind 127.0.0.1 (%s)\n", strerror(errno));
        return 1;
    }
    if (o->out_port > 0) {
        gout->fd = bind_udp(0);
        if (gout->fd < 0) {
            fprintf(stderr, "fcu_sil: cannot bind 127.0.0.1 (%s)\n", strerror(errno));
            return 1;
        }
        gout->peer.sin_family = AF_INET;
        gout->peer.sin_port = htons((uint16_t)o->out_port);
        gout->peer.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
        gout->have_peer = 1;
        gcs_out_link = gout;
    }
    return 0;
}

/* Both ground links sign with the key: link 0 from the FCU's time alone (its bytes do not depend on the wall
 * clock); link 1 from the wall clock at the start, as a ground station with a clock expects a new stream to be. */
static void start_signing(uint8_t key[32])
{
    struct timespec now;
    uint64_t t0 = 0u;
    if ((clock_gettime(CLOCK_REALTIME, &now) == 0) && (now.tv_sec > SIGNING_EPOCH_S)) {
        t0 = (uint64_t)(now.tv_sec - SIGNING_EPOCH_S) * 100000u + (uint64_t)now.tv_nsec / 10000u;
    }
    (void)fcu_gcs_link_set_key(0u, key, 0u);
    (void)fcu_gcs_link_set_key(1u, key, t0);
    memset(key, 0, 32u);
}

/* What the HIL link has delivered: the latest signals, its counters, the newest simulation time. */
typedef struct {
    float sig[FCU_N_SIG];
    uint32_t rx;
    uint32_t tx;
    uint64_t sim_us;    /* newest simulation time heard on the HIL link */
    int sim_heard;
} hil_state_t;

/* HIL_SENSOR: the sample stepped on, answered with HIL_ACTUATOR_CONTROLS (each surface over its limit). */
static void hil_sensor(const mavlink_message_t *msg, hil_state_t *h, link_t *hil, link_t *gcs,
                       const fcu_config_t *cfg)
{
    mavlink_hil_sensor_t s;
    mavlink_msg_hil_sensor_decode(msg, &s);
    h->sig[FCU_SIG_P] = s.xgyro;
    h->sig[FCU_SIG_Q] = s.ygyro;
    h->sig[FCU_SIG_R] = s.zgyro;
    /* HIL_SENSOR carries m/s^2; the FCU's signals are in the vehicle's ft/s^2 */
    h->sig[FCU_SIG_AX] = s.xacc / 0.3048f;
    h->sig[FCU_SIG_AY] = s.yacc / 0.3048f;
    h->sig[FCU_SIG_AZ] = s.zacc / 0.3048f;
    h->sim_us = (s.time_usec > h->sim_us) ? s.time_usec : h->sim_us;
    h->sim_heard = 1;
    (void)fcu_step_sample(s.time_usec, h->sig); /* refused (time_stale): the last command is answered */
    flush_gcs(gcs);
    fcu_status_t st;
    fcu_get_status(&st);
    float controls[16] = { 0.0f };
    for (int k = 0; k < FCU_N_SURF; k++) {
        controls[k] = st.u_cmd_deg[k] / cfg->surf_limit_deg[k];
    }
    mavlink_message_t out;
    uint8_t tx[MAVLINK_MAX_PACKET_LEN];
    (void)mavlink_msg_hil_actuator_controls_pack_chan(
        FCU_SYSID, FCU_COMPID, MAVLINK_COMM_1, &out, s.time_usec, controls,
        (uint8_t)(MAV_MODE_FLAG_SAFETY_ARMED | MAV_MODE_FLAG_HIL_ENABLED),
        (uint64_t)HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP);
    link_send(hil, tx, mavlink_msg_to_send_buffer(tx, &out));
    fcu_count_add(&h->tx, 1u);
}

/* COMMAND_LONG MAV_CMD_REQUEST_MESSAGE for CRM_STATUS: answered with link 0's counters, and then ground link
 * 1's when it is served. */
static void hil_command(const mavlink_message_t *msg, hil_state_t *h, link_t *hil, link_t *gcs)
{
    mavlink_command_long_t c;
    mavlink_msg_command_long_decode(msg, &c);
    if ((c.command != MAV_CMD_REQUEST_MESSAGE) || ((int)c.param1 != MAVLINK_MSG_ID_CRM_STATUS)) {
        return;
    }
    uint8_t tx[MAVLINK_MAX_PACKET_LEN];
    const uint32_t n_status = (gcs_out_link != NULL) ? 2u : 1u;
    uint32_t hil_tx_next = h->tx;   /* with the CRM_STATUS answered now */
    fcu_count_add(&hil_tx_next, n_status);
    fcu_hil_counted(h->rx, hil_tx_next);
    fcu_gcs_send_status();
    flush_gcs(gcs);
    for (uint32_t l = 0u; l < n_status; l++) {
        link_send(hil, tx, fcu_hil_status_link(l, tx, sizeof tx));
        fcu_count_add(&h->tx, 1u);
    }
}

/* One HIL datagram, message by message. */
static void hil_datagram(const uint8_t *buf, size_t n, hil_state_t *h, link_t *hil, link_t *gcs,
                         const fcu_config_t *cfg)
{
    for (size_t i = 0; i < n; i++) {
        if (mavlink_parse_char(MAVLINK_COMM_1, buf[i], &hil->msg, &hil->status) == 0u) {
            continue;
        }
        fcu_count_add(&h->rx, 1u);
        switch (hil->msg.msgid) {
        case MAVLINK_MSG_ID_HIL_STATE_QUATERNION: {
            mavlink_hil_state_quaternion_t s;
            mavlink_msg_hil_state_quaternion_decode(&hil->msg, &s);
            h->sim_us = (s.time_usec > h->sim_us) ? s.time_usec : h->sim_us;
            h->sim_heard = 1;
            quat_to_euler(s.attitude_quaternion, &h->sig[FCU_SIG_PHI], &h->sig[FCU_SIG_THETA],
                          &h->sig[FCU_SIG_PSI]);
            break;
        }
        case MAVLINK_MSG_ID_HIL_SENSOR:
            hil_sensor(&hil->msg, h, hil, gcs, cfg);
            break;
        case MAVLINK_MSG_ID_COMMAND_LONG:
            hil_command(&hil->msg, h, hil, gcs);
            break;
        default:
            break;
        }
    }
    if (h->sim_heard != 0) {
        fcu_tick(h->sim_us);
        flush_gcs(gcs);
    }
}

/* Until killed: ground datagrams of both links, HIL datagrams stepped on. Returns 1 if poll fails. */
static int serve(link_t *hil, link_t *gcs, link_t *gout, const fcu_config_t *cfg)
{
    hil_state_t h;
    memset(&h, 0, sizeof h);
    for (int i = 0; i < FCU_N_SIG; i++) {
        h.sig[i] = NAN;
    }
    /* room for the largest UDP datagram (65507 bytes over IPv4): a datagram is always read whole */
    static uint8_t buf[65536];
    for (;;) {
        struct pollfd pf[3] = { { hil->fd, POLLIN, 0 }, { gcs->fd, POLLIN, 0 }, { gout->fd, POLLIN, 0 } };
        if (poll(pf, (gout->fd >= 0) ? 3u : 2u, -1) < 0) {
            if (errno == EINTR) {
                continue;
            }
            return 1;
        }
        if ((pf[1].revents & POLLIN) != 0) {
            ssize_t n = recv_counted(gcs, 0u, buf, sizeof buf);
            if (n > 0) {
                gcs->have_peer = 1;
                (void)fcu_gcs_rx(buf, (size_t)n);
                flush_gcs(gcs);
            }
        }
        if ((gout->fd >= 0) && ((pf[2].revents & POLLIN) != 0)) {
            link_t from;   /* link 1 answers its fixed peer, whoever sent */
            memset(&from, 0, sizeof from);
            from.fd = gout->fd;
            ssize_t n = recv_counted(&from, 1u, buf, sizeof buf);
            if (n > 0) {
                (void)fcu_gcs_link_rx(1u, buf, (size_t)n);
                flush_gcs(gcs);
            }
        }
        if ((pf[0].revents & POLLIN) == 0) {
            continue;
        }
        socklen_t al = sizeof hil->peer;
        ssize_t n = recvfrom(hil->fd, buf, sizeof buf, 0, (struct sockaddr *)&hil->peer, &al);
        if (n > 0) {
            hil->have_peer = 1;
            hil_datagram(buf, (size_t)n, &h, hil, gcs, cfg);
        }
    }
}

int main(int argc, char **argv)
{
    static options_t o;
    const int bad = parse_options(argc, argv, &o);
    if (bad != 0) {
        return bad;
    }
    link_t hil;
    link_t gcs;
    static link_t gout;
    if (open_links(&o, &hil, &gcs, &gout) != 0) {
        return 1;
    }
    if (fcu_init(&o.cfg) != 0) {
        fprintf(stderr, "fcu_sil: the flight code refused the trim (outside the declared ranges)\n");
        return 2;
    }
    fcu_gcs_link_enable(1u, o.out_port > 0);
    if (o.have_key != 0) {
        start_signing(o.key);
    }
    printf("fcu_sil ready %d %d\n", bound_port(hil.fd), bound_port(gcs.fd));
    fflush(stdout);
    return serve(&hil, &gcs, &gout, &o.cfg);
}

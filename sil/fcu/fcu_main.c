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

int main(int argc, char **argv)
{
    int hil_port = 0;
    int gcs_port = 0;
    int out_port = -1;
    const char *key_file = NULL;
    uint8_t key[32];
    fcu_config_t cfg;
    memset(&cfg, 0, sizeof cfg);
    for (int i = 0; i < FCU_N_SURF; i++) {
        cfg.surf_limit_deg[i] = 30.0f;
    }
    for (int i = 1; i < argc; i++) {
        const char *k = argv[i];
        if (i + 1 >= argc) {
            return usage("option without a value");
        }
        const char *v = argv[++i];
        int bad = 0;
        if (strcmp(k, "--hil") == 0) {
            hil_port = atoi(v);
        } else if (strcmp(k, "--gcs") == 0) {
            gcs_port = atoi(v);
        } else if (strcmp(k, "--gcs-out") == 0) {
            out_port = atoi(v);
            bad = ((out_port < 1) || (out_port > 65535)) ? -1 : 0;
        } else if (strcmp(k, "--u-trim") == 0) {
            bad = parse_list(v, cfg.u_trim_deg, FCU_N_SURF);
        } else if (strcmp(k, "--y-trim") == 0) {
            bad = parse_list(v, cfg.y_trim, FCU_N_SIG);
        } else if (strcmp(k, "--limit") == 0) {
            bad = parse_list(v, cfg.surf_limit_deg, FCU_N_SURF);
        } else if (strcmp(k, "--phi-cmd") == 0) {
            bad = parse_list(v, &cfg.phi_cmd_rad, 1);
        } else if (strcmp(k, "--q-cmd") == 0) {
            bad = parse_list(v, &cfg.q_cmd_rad_s, 1);
        } else if (strcmp(k, "--adapt") == 0) {
            cfg.adapt = (uint8_t)(atoi(v) != 0);
        } else if (strcmp(k, "--key-file") == 0) {
            key_file = v;
            if (read_key(v, key) != 0) {
                fprintf(stderr, "fcu_sil: --key-file %s: not readable or not 64 hex digits (a 32-byte key)\n", v);
                return 2;
            }
        } else {
            return usage("unknown option");
        }
        if (bad != 0) {
            return usage("bad list value");
        }
    }
    if ((hil_port < 0) || (gcs_port < 0) || (hil_port > 65535) || (gcs_port > 65535)) {
        return usage("--hil PORT and --gcs PORT must be 0 to 65535");
    }
    link_t hil;
    link_t gcs;
    memset(&hil, 0, sizeof hil);
    memset(&gcs, 0, sizeof gcs);
    hil.fd = bind_udp(hil_port);
    gcs.fd = bind_udp(gcs_port);
    if ((hil.fd < 0) || (gcs.fd < 0)) {
        fprintf(stderr, "fcu_sil: cannot bind 127.0.0.1 (%s)\n", strerror(errno));
        return 1;
    }
    cfg.servo_hil = 1u;
    link_t gout;
    memset(&gout, 0, sizeof gout);
    gout.fd = -1;
    if (out_port > 0) {
        gout.fd = bind_udp(0);
        if (gout.fd < 0) {
            fprintf(stderr, "fcu_sil: cannot bind 127.0.0.1 (%s)\n", strerror(errno));
            return 1;
        }
        gout.peer.sin_family = AF_INET;
        gout.peer.sin_port = htons((uint16_t)out_port);
        gout.peer.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
        gout.have_peer = 1;
        gcs_out_link = &gout;
    }
    if (fcu_init(&cfg) != 0) {
        fprintf(stderr, "fcu_sil: the flight code refused the trim (outside the declared ranges)\n");
        return 2;
    }
    fcu_gcs_link_enable(1u, out_port > 0);
    if (key_file != NULL) {
        /* link 0 signs from the FCU's time alone (its bytes do not depend on the wall clock); link 1 from the
         * wall clock at the start, as a ground station with a clock expects a new stream to be */
        struct timespec now;
        uint64_t t0 = 0u;
        if ((clock_gettime(CLOCK_REALTIME, &now) == 0) && (now.tv_sec > SIGNING_EPOCH_S)) {
            t0 = (uint64_t)(now.tv_sec - SIGNING_EPOCH_S) * 100000u + (uint64_t)now.tv_nsec / 10000u;
        }
        (void)fcu_gcs_link_set_key(0u, key, 0u);
        (void)fcu_gcs_link_set_key(1u, key, t0);
        memset(key, 0, sizeof key);
    }
    printf("fcu_sil ready %d %d\n", bound_port(hil.fd), bound_port(gcs.fd));
    fflush(stdout);

    float sig[FCU_N_SIG];
    for (int i = 0; i < FCU_N_SIG; i++) {
        sig[i] = NAN;
    }
    uint32_t hil_rx = 0u;
    uint32_t hil_tx = 0u;
    uint64_t sim_us = 0u;   /* newest simulation time heard on the HIL link */
    int sim_heard = 0;
    /* room for the largest UDP datagram (65507 bytes over IPv4): a datagram is always read whole */
    static uint8_t buf[65536];
    for (;;) {
        struct pollfd pf[3] = { { hil.fd, POLLIN, 0 }, { gcs.fd, POLLIN, 0 }, { gout.fd, POLLIN, 0 } };
        if (poll(pf, (gout.fd >= 0) ? 3u : 2u, -1) < 0) {
            if (errno == EINTR) {
                continue;
            }
            return 1;
        }
        if ((pf[1].revents & POLLIN) != 0) {
            ssize_t n = recv_counted(&gcs, 0u, buf, sizeof buf);
            if (n > 0) {
                gcs.have_peer = 1;
                (void)fcu_gcs_rx(buf, (size_t)n);
                flush_gcs(&gcs);
            }
        }
        if ((gout.fd >= 0) && ((pf[2].revents & POLLIN) != 0)) {
            link_t from;   /* link 1 answers its fixed peer, whoever sent */
            memset(&from, 0, sizeof from);
            from.fd = gout.fd;
            ssize_t n = recv_counted(&from, 1u, buf, sizeof buf);
            if (n > 0) {
                (void)fcu_gcs_link_rx(1u, buf, (size_t)n);
                flush_gcs(&gcs);
            }
        }
        if ((pf[0].revents & POLLIN) == 0) {
            continue;
        }
        socklen_t al = sizeof hil.peer;
        ssize_t n = recvfrom(hil.fd, buf, sizeof buf, 0, (struct sockaddr *)&hil.peer, &al);
        if (n <= 0) {
            continue;
        }
        hil.have_peer = 1;
        for (ssize_t i = 0; i < n; i++) {
            if (mavlink_parse_char(MAVLINK_COMM_1, buf[i], &hil.msg, &hil.status) == 0u) {
                continue;
            }
            fcu_count_add(&hil_rx, 1u);
            mavlink_message_t out;
            uint8_t tx[MAVLINK_MAX_PACKET_LEN];
            switch (hil.msg.msgid) {
            case MAVLINK_MSG_ID_HIL_STATE_QUATERNION: {
                mavlink_hil_state_quaternion_t s;
                mavlink_msg_hil_state_quaternion_decode(&hil.msg, &s);
                sim_us = (s.time_usec > sim_us) ? s.time_usec : sim_us;
                sim_heard = 1;
                quat_to_euler(s.attitude_quaternion, &sig[FCU_SIG_PHI], &sig[FCU_SIG_THETA], &sig[FCU_SIG_PSI]);
                break;
            }
            case MAVLINK_MSG_ID_HIL_SENSOR: {
                mavlink_hil_sensor_t s;
                mavlink_msg_hil_sensor_decode(&hil.msg, &s);
                sig[FCU_SIG_P] = s.xgyro;
                sig[FCU_SIG_Q] = s.ygyro;
                sig[FCU_SIG_R] = s.zgyro;
                /* HIL_SENSOR carries m/s^2; the FCU's signals are in the vehicle's ft/s^2 */
                sig[FCU_SIG_AX] = s.xacc / 0.3048f;
                sig[FCU_SIG_AY] = s.yacc / 0.3048f;
                sig[FCU_SIG_AZ] = s.zacc / 0.3048f;
                sim_us = (s.time_usec > sim_us) ? s.time_usec : sim_us;
                sim_heard = 1;
                (void)fcu_step_sample(s.time_usec, sig); /* refused (time_stale): the last command is answered */
                flush_gcs(&gcs);
                fcu_status_t st;
                fcu_get_status(&st);
                float controls[16] = { 0.0f };
                for (int k = 0; k < FCU_N_SURF; k++) {
                    controls[k] = st.u_cmd_deg[k] / cfg.surf_limit_deg[k];
                }
                (void)mavlink_msg_hil_actuator_controls_pack_chan(
                    FCU_SYSID, FCU_COMPID, MAVLINK_COMM_1, &out, s.time_usec, controls,
                    (uint8_t)(MAV_MODE_FLAG_SAFETY_ARMED | MAV_MODE_FLAG_HIL_ENABLED),
                    (uint64_t)HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP);
                link_send(&hil, tx, mavlink_msg_to_send_buffer(tx, &out));
                fcu_count_add(&hil_tx, 1u);
                break;
            }
            case MAVLINK_MSG_ID_COMMAND_LONG: {
                mavlink_command_long_t c;
                mavlink_msg_command_long_decode(&hil.msg, &c);
                if ((c.command == MAV_CMD_REQUEST_MESSAGE) && ((int)c.param1 == MAVLINK_MSG_ID_CRM_STATUS)) {
                    /* answered with link 0's counters, and then ground link 1's when it is served */
                    const uint32_t n_status = (gcs_out_link != NULL) ? 2u : 1u;
                    uint32_t hil_tx_next = hil_tx;   /* with the CRM_STATUS answered now */
                    fcu_count_add(&hil_tx_next, n_status);
                    fcu_hil_counted(hil_rx, hil_tx_next);
                    fcu_gcs_send_status();
                    flush_gcs(&gcs);
                    for (uint32_t l = 0u; l < n_status; l++) {
                        link_send(&hil, tx, fcu_hil_status_link(l, tx, sizeof tx));
                        fcu_count_add(&hil_tx, 1u);
                    }
                }
                break;
            }
            default:
                break;
            }
        }
        if (sim_heard != 0) {
            fcu_tick(sim_us);
            flush_gcs(&gcs);
        }
    }
}

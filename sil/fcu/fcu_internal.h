/* crmgen SIL flight computer: what its files share (fcu.h is the public contract).
 *
 * fcu.c          init, the step of both axes, the status read-out
 * fcu_can.c      frame checks and decoding, sample assembly, servo commands
 * fcu_gcs.c      the two MAVLink ground links: telemetry, set-points, commands, parameters
 * fcu_surface.c  the surface monitor (servo feedback against command)
 * fcu_time.c     the sample time check, the watchdog (fcu_tick), message times
 *
 * All state is the one static fcu_state below (one FCU per process). */
#ifndef FCU_INTERNAL_H
#define FCU_INTERNAL_H

#include "fcu.h"

#include "crmgen/mavlink.h"

#if (FCU_SENSOR_LOST_PERIODS < 1u) || (FCU_SURF_FAULT_SAMPLES < 1u) || (FCU_SURF_FAULT_SAMPLES > 255u)
#error "fcu: FCU_SENSOR_LOST_PERIODS must be >= 1, FCU_SURF_FAULT_SAMPLES 1..255"
#endif

/* Frame slots, one rolling counter each. */
enum {
    RX_IMU_RATES = 0, RX_IMU_ATT, RX_IMU_ACC, RX_ADS_AIR, RX_IMU_TIME,
    RX_FB_ELEV, RX_FB_AIL, RX_FB_RUD, RX_N
};

#define CAN_TXQ 8u
#define GCS_TXQ 16u

typedef struct {
    uint16_t len;
    uint8_t data[MAVLINK_MAX_PACKET_LEN];
} gcs_slot_t;

/* One ground link: its transmit queue, its parser, its counters. */
typedef struct {
    gcs_slot_t txq[GCS_TXQ];
    uint32_t txq_head, txq_len;     /* oldest queued message, number queued */
    mavlink_message_t rx_buf;       /* message being parsed (the parser's buffer) */
    mavlink_message_t rx_msg;       /* the last message framed */
    mavlink_status_t rx_status;     /* the parser's state: this link's own, reset at every datagram's end */
    uint8_t enabled;
    uint16_t param_next;            /* next PARAM_VALUE of a list request (FCU_N_PARAMS: none pending) */
    /* MAVLink 2 signing (fcu_gcs_link_set_key): the link's key, its own time stamp, and the last time stamp
     * accepted from each stream that sent to it; in use while rx_status.signing points to signing */
    mavlink_signing_t signing;
    mavlink_signing_streams_t streams;
    uint64_t sign_t0;               /* signing time stamp of the FCU's time 0 (fcu_gcs_link_set_key) */
    /* this link's counters, in fcu_state.status.counters (gcs_* for link 0, gcs_out_* for link 1) */
    uint32_t *rx, *tx, *dropped, *parse_errors, *bad_setpoint, *bad_command, *kernel_dropped;
    uint32_t *unsigned_refused, *bad_signature, *replay;
} gcs_link_t;

typedef struct {
    fcu_status_t status;            /* what fcu_get_status returns */
    fcu_config_t config;            /* as given to fcu_init */
    uint8_t adapt_frozen;           /* the last step's input was refused by an axis (adaptation frozen) */
    /* CAN receive (fcu_can.c) */
    float sample[FCU_N_SIG];        /* sample being assembled from frames */
    uint32_t sample_groups;         /* sensor groups (GRP_* in fcu_can.c) received for it */
    int16_t rx_last_counter[RX_N];  /* rolling counter of the last frame per slot; -1: none seen yet */
    /* CAN transmit: servo commands (fcu_can.c) */
    uint8_t cmd_tx_counter[FCU_N_SURF];  /* rolling counter of the next command frame per surface */
    fcu_can_frame_t can_txq[CAN_TXQ];
    uint32_t can_txq_head, can_txq_len;
    /* ground links (fcu_gcs.c) */
    gcs_link_t links[FCU_GCS_LINKS];
    /* sample time check (fcu_time.c) */
    uint8_t have_sample;            /* a sample was accepted since fcu_init */
    uint64_t last_sample_us;        /* its time stamp */
    /* watchdog (fcu_tick, fcu_time.c) */
    uint8_t wd_started;
    uint8_t wd_rx;                  /* a sample was accepted since the last tick */
    uint64_t wd_rx_us;              /* scheduler's time of the last tick that had one (or of the first tick) */
    uint64_t wd_counted;            /* periods of the current gap already counted in sample_missed */
    uint64_t wd_status_next;        /* overdue periods at which the next CRM_STATUS is due while lost */
    /* surface monitor (fcu_surface.c) */
    float cmd_sent_deg[FCU_N_SURF]; /* last command queued to each servo */
    uint8_t cmd_sent[FCU_N_SURF];   /* 1: an enabled command was queued (the servo follows it) */
    uint8_t surf_run_out[FCU_N_SURF];  /* feedback samples in a row outside the band (at most the limit) */
    uint8_t surf_run_in[FCU_N_SURF];   /* ... inside the band while declared (reset at the limit) */
} fcu_state_t;

extern fcu_state_t fcu_state;

/* fcu.c */
/* (fcu_count_add, the saturating count, is in fcu.h: the scheduler counts with it too) */
void fcu_set_nan(float *v, uint32_t n);
void fcu_step(uint64_t t_us, const float sig[FCU_N_SIG]);

/* fcu_can.c */
void fcu_can_init(void);
void fcu_can_send_commands(void);

/* fcu_gcs.c */
void fcu_gcs_init(void);
void fcu_gcs_telemetry(void);
void fcu_gcs_heartbeat_all(void);
void fcu_gcs_status_all(uint8_t with_sys);

/* fcu_surface.c */
void fcu_surface_check(uint32_t surface, float pos_deg);

/* fcu_time.c */
int fcu_time_accept(uint64_t t_us);
uint64_t fcu_time_unwrap_us(uint32_t stamp);
uint32_t fcu_time_msg_ms(void);
uint64_t fcu_time_now_us(void);
uint32_t fcu_time_next_step_ms(void);

#endif

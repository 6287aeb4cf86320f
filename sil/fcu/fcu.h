/* crmgen SIL flight computer (FCU): the application layer around the generated CRM controllers.
 *
 * The stand-in for an autopilot's glue (PX4's mc_rate_control beside its rate_control library): it owns
 * the bus codecs, checks every frame (length, CRC-8, rolling counter), assembles a sensor sample per tick,
 * steps both axes once per sample, adds the trim, encodes the servo commands, and reports telemetry.
 * The generated controllers never see a bus: they get measurements in design units and return surface
 * perturbation commands in deg (fcu_axes.h, generated per design by sil/build.py).
 *
 * Memory: static only (one FCU per process). No malloc, no recursion, bounded loops.
 * Time: the FCU never reads a clock. Time comes with the sample (IMU_TIME frame or HIL_SENSOR.time_usec),
 * and the scheduler that owns time (in the SIL: the bus node or the HIL loop) calls fcu_tick(now) once per
 * tick, so a run is the same at any speed.
 * Faults are counted in fcu_counters_t, never printed; the faults present now are bits of fcu_status_t.flags.
 * Counters saturate: one at UINT32_MAX stays there (a counter that wrapped to 0 would hide a fault).
 * Every counter and the flags go to the ground in CRM_STATUS.
 *
 * Faults the FCU detects, and what it does:
 * - frame faults (unknown ID, length, CRC, repeated rolling counter): frame rejected, counted per reason;
 *   a counter jump is accepted and counted (can_skipped);
 * - a sensor group missing or flagged invalid: stepped as missing (NaN), counted (stale); the flight code
 *   refuses the step's input and holds (its faults_lon / faults_lat), adaptation frozen;
 * - a sample whose time stamp does not advance (repeated, older, less than one period later): refused, not
 *   stepped (time_stale); one that advances by more than one period: stepped, the skipped periods counted
 *   (time_gap);
 * - no sample at all: fcu_tick counts every sample period that passes without one (sample_missed); after
 *   FCU_SENSOR_LOST_PERIODS the FCU declares sensor loss (FCU_FLAG_SENSOR_LOST, sensor_lost, a CRM_STATUS
 *   and a HEARTBEAT with MAV_STATE_CRITICAL at once): it takes no step, so the servos hold the last command
 *   and Theta does not move; the flag clears at the next accepted sample;
 * - a sample older than the scheduler's time (transport delay): stepped, counted (sample_late, flag);
 * - a surface that does not follow its command: FCU_FLAG_SURF_* and surf_fault_* (see FCU_SURF_BAND_deg);
 * - with a signing key on a ground link (fcu_gcs_link_set_key): a message unsigned, signed with another key,
 *   or replayed (time stamp not newer than its stream's last): refused, not answered, counted by kind
 *   (gcs_unsigned, gcs_bad_signature, gcs_replay);
 * - bytes on the ground link the MAVLink parser cannot frame: gcs_parse_errors; a set-point out of range
 *   or not finite: refused, answered REJECTED, counted (gcs_bad_setpoint); a command it cannot carry out (a
 *   mode that cannot be set, disarm in flight, a parameter write): refused, answered, counted
 *   (gcs_bad_command).
 *
 * Ground links (FCU_GCS_LINKS): link 0 is the SIL's own ground station, link 1 an outside one (MAVProxy,
 * QGroundControl) once fcu_gcs_link_enable(1, 1) is called. Telemetry goes to every enabled link, each with
 * its own MAVLink channel (packet sequence) and its own counters; an answer (CRM_SETPOINT_ACK, COMMAND_ACK,
 * PARAM_VALUE, a requested message) goes to the link the request came on. What link 1 sends reaches the
 * flight only through its own commands: link 0's messages and counters (the gcs_* counters are per link) are
 * the same with or without it.
 * The ground link serves: CRM_SETPOINT; COMMAND_LONG MAV_CMD_DO_SET_MODE (CRM_MODE_BASELINE or _ADAPTIVE),
 * MAV_CMD_COMPONENT_ARM_DISARM (arm: accepted, the vehicle flies armed; disarm: refused),
 * MAV_CMD_REQUEST_MESSAGE (HEARTBEAT, SYS_STATUS, CRM_STATUS), anything else answered UNSUPPORTED; SET_MODE;
 * and the parameter protocol, read-only (PARAM_REQUEST_LIST, PARAM_REQUEST_READ, PARAM_SET answered with
 * the unchanged value): the design's SHA-256, rate, back-end, surface limits and trim, set-point ranges.
 * MAVLink FTP is not served: each FILE_TRANSFER_PROTOCOL request is answered with a NAK (ERR_UnknownCommand;
 * TerminateSession and ResetSessions with an ACK), so that a ground station falls back to the parameter
 * protocol at once.
 */
#ifndef CRMGEN_FCU_H
#define CRMGEN_FCU_H

#include <stddef.h>
#include <stdint.h>

#include "fcu_axes.h"

/* The FCU library's interface version (parameter FCU_ABI): raised with each change of its public types or
 * functions. */
#define FCU_ABI 5

/* Sample periods of the scheduler's time with no accepted sample after which the FCU declares sensor loss.
 * 4 periods (10 ms at 400 Hz): the period of the slow sensor groups (IMU_ACC, ADS_AIR at 100 Hz), about the
 * servo's own lag (2 zeta / wn = 9.3 ms); longer, the held command is older than anything the loop was
 * designed with. */
#ifndef FCU_SENSOR_LOST_PERIODS
#define FCU_SENSOR_LOST_PERIODS 4u
#endif

/* Bumpless change from adaptive to baseline: Theta is not zeroed at once (a step of the command, a surface-rate
 * step) but faded out over FCU_ADAPT_FADE_US: from the change on, the adaptive law stops (Theta held) and the
 * command blends linearly, step by step, from that law's to the baseline's (Theta = 0, the same controller
 * state otherwise), ending on the baseline alone. 1 s: the command's change is spread over 400 steps, a rate
 * well below the surfaces' 100 deg/s for any Theta the adaptive law reaches here. A change back to adaptive
 * during the fade ends it: adaptation resumes from the Theta held. */
#ifndef FCU_ADAPT_FADE_US
#define FCU_ADAPT_FADE_US 1000000u
#endif

/* Surface monitor: a surface is declared not following (stuck, failed, disconnected) when |command - reported
 * position| exceeds FCU_SURF_BAND_deg on FCU_SURF_FAULT_SAMPLES SRV_FB samples in a row (100 Hz: 30 ms), and
 * cleared after as many samples inside the band. The command compared is the one sent last, which the
 * servo has been following for one tick when its feedback arrives.
 * The band from the actuator model (Table 1: second order, wn 150 rad/s, zeta 0.7, 100 deg/s, +-30 deg) and
 * the flight code's own rate limit on its commands (100 deg/s, 0.25 deg per 2.5 ms step): a healthy servo
 * lags a ramp at the rate limit by 2 zeta / wn * 100 deg/s = 0.93 deg; the worst over any command the flight
 * code can emit is the L1 norm of the servo's sampled step-error response times 0.25 deg, 0.95 deg (linear),
 * and 1.02 deg measured with the rate-limited model over triangle commands at the rate limit (periods 2.5 ms
 * to 1 s, amplitudes 0.5 to 29 deg). Quantisation (0.001 deg each way) is negligible. The band is twice the
 * worst healthy lag: it leaves room for the 0.5 deg surface disturbance of the drift runs and for a slower
 * servo, and a stuck surface shows within a few samples of the commands moving 2 deg away from it. Measured
 * in the SIL (float32): at most 0.03 deg in the paper's three scenarios, 1.10 deg over the 600 s drift run
 * (sensor noise, 0.5 deg disturbance on every surface).
 * A surface stuck where the command happens to be cannot be seen until the command moves. */
#ifndef FCU_SURF_BAND_deg
#define FCU_SURF_BAND_deg 2.0f
#endif
#ifndef FCU_SURF_FAULT_SAMPLES
#define FCU_SURF_FAULT_SAMPLES 3u
#endif

/* fcu_status_t.flags: faults declared now (the values of the dialect's CRM_STATUS_FLAGS, checked in fcu_gcs.c). */
#define FCU_FLAG_SENSOR_LOST 0x01u
#define FCU_FLAG_SURF_ELEV 0x02u      /* FCU_FLAG_SURF_ELEV << surface index */
#define FCU_FLAG_SURF_AIL 0x04u
#define FCU_FLAG_SURF_RUD 0x08u
#define FCU_FLAG_SAMPLE_LATE 0x10u
#define FCU_FLAG_TRIM_REFUSED 0x20u

/* IMU_TIME.VALID: a bit per sensor group, set when the sensor vouches for the group's sample of that time. */
#define FCU_VALID_RATES 0x1u   /* IMU_RATES: p, q, r */
#define FCU_VALID_ATT 0x2u     /* IMU_ATT: phi, theta, psi */
#define FCU_VALID_ACC 0x4u     /* IMU_ACC: ax, ay, az */
#define FCU_VALID_AIR 0x8u     /* ADS_AIR: alpha, beta, Mach */

/* Telemetry period, in controller steps: ATTITUDE, CRM_SURFACES, CRM_ADAPT. */
#ifndef FCU_TELEM_DIV
#define FCU_TELEM_DIV 8u
#endif
/* CRM_STATUS period and HEARTBEAT period, in steps. */
#ifndef FCU_STATUS_DIV
#define FCU_STATUS_DIV 40u
#endif
#ifndef FCU_HEARTBEAT_DIV
#define FCU_HEARTBEAT_DIV 400u
#endif

/* Ground links: 0 the SIL's own ground station, 1 an outside one. */
#define FCU_GCS_LINKS 2u

/* HEARTBEAT custom_mode: the dialect's CRM_MODE (checked in fcu_gcs.c). */
#define FCU_MODE_BASELINE 100u
#define FCU_MODE_ADAPTIVE 101u
#define FCU_MODE_ADAPT_FROZEN 102u
#define FCU_MODE_HOLD 103u

#define FCU_SYSID 1u
#define FCU_COMPID 1u /* MAV_COMP_ID_AUTOPILOT1 */

typedef struct {
    uint32_t steps;           /* controller steps taken */
    uint32_t can_rx;          /* frames accepted */
    uint32_t can_tx;          /* frames sent (servo commands) */
    uint32_t can_rejected;    /* frames rejected, sum of the four below */
    uint32_t can_bad_id;      /* unknown identifier */
    uint32_t can_bad_len;     /* wrong length */
    uint32_t can_bad_crc;     /* checksum mismatch */
    uint32_t can_repeated;    /* rolling counter repeated: stale data */
    uint32_t can_skipped;     /* rolling counter jumped: frames lost upstream (frame accepted) */
    uint32_t gcs_rx;          /* ground link 0: MAVLink messages received (parsed, CRC good) */
    uint32_t gcs_tx;          /* ground link 0: MAVLink messages queued for sending */
    uint32_t gcs_dropped;     /* ground link 0: messages not queued, queue full */
    uint32_t gcs_bad_setpoint;/* ground link 0: CRM_SETPOINT rejected (range or non-finite) */
    uint32_t hil_rx;          /* HIL messages received (separate-process mode) */
    uint32_t hil_tx;          /* HIL messages sent (separate-process mode) */
    uint32_t stale;           /* steps taken with a missing sensor group in the sample */
    uint32_t faults_lon;      /* fault count of the longitudinal flight code */
    uint32_t faults_lat;      /* fault count of the lateral flight code */
    uint32_t can_tx_dropped;  /* servo command frames not queued: queue full (not drained since last step) */
    uint32_t trim_refused;    /* axes whose flight code refused the configured trim (fcu_init): do not fly */
    uint32_t gcs_parse_errors;/* ground-link parse errors: bad CRC, bad length (a length byte
                               * over the parser's maximum, or a payload longer than its message's),
                               * incompatible flags, a packet cut at its datagram's end; bytes outside a
                               * packet and messages of an id the dialect lacks are skipped, not counted */
    uint32_t time_stale;      /* samples refused: time stamp repeated, older, or less than a period later */
    uint32_t time_gap;        /* sample periods skipped by the stamps of accepted samples */
    uint32_t sample_missed;   /* sample periods of the scheduler's time without an accepted sample (fcu_tick) */
    uint32_t sample_late;     /* accepted samples a period or more older than the scheduler's time (fcu_tick) */
    uint32_t sensor_lost;     /* sensor-loss declarations (FCU_FLAG_SENSOR_LOST raised) */
    uint32_t surf_fault_elev; /* surface-monitor declarations, per surface (FCU_FLAG_SURF_* raised) */
    uint32_t surf_fault_ail;
    uint32_t surf_fault_rud;
    uint32_t gcs_bad_command; /* ground link 0: commands refused (mode not settable, disarm, PARAM_SET) */
    uint32_t gcs_kernel_dropped; /* ground link 0: datagrams its socket's kernel dropped, as the scheduler
                               * was told (fcu_gcs_link_kernel_dropped) */
    uint32_t gcs_unsigned;    /* ground link 0, signing on (fcu_gcs_link_set_key): messages refused unsigned */
    uint32_t gcs_bad_signature; /* ... refused: signed, but not with the link's key */
    uint32_t gcs_replay;      /* ... refused: signed with the key, but the time stamp is not newer than the last
                               * accepted one of its stream, or a new stream's is more than 60 s older than
                               * the link's own (or a 17th stream: its time stamp cannot be checked) */
    uint32_t gcs_out_rx;      /* gcs_rx, gcs_tx, gcs_dropped, gcs_parse_errors, gcs_bad_setpoint, */
    uint32_t gcs_out_tx;      /* gcs_bad_command, gcs_kernel_dropped, gcs_unsigned, gcs_bad_signature and */
                              /* gcs_replay of ground link 1 (outside) */
    uint32_t gcs_out_dropped;
    uint32_t gcs_out_parse_errors;
    uint32_t gcs_out_bad_setpoint;
    uint32_t gcs_out_bad_command;
    uint32_t gcs_out_kernel_dropped;
    uint32_t gcs_out_unsigned;
    uint32_t gcs_out_bad_signature;
    uint32_t gcs_out_replay;
} fcu_counters_t;

/* Configuration: nominal trim of the vehicle the flight code was designed for (the controllers work in
 * perturbations about it) and the surface limits used to normalise HIL_ACTUATOR_CONTROLS. */
typedef struct {
    float u_trim_deg[FCU_N_SURF];   /* elevator, aileron, rudder trim deflection, deg */
    float y_trim[FCU_N_SIG];        /* trim value of each sensor signal, subtracted before the step */
    float surf_limit_deg[FCU_N_SURF];
    float phi_cmd_rad;              /* initial set-point */
    float q_cmd_rad_s;
    uint8_t adapt;                  /* initial adaptation switch */
    uint8_t servo_hil;              /* 1: the servos take u_cmd_deg over HIL, no CAN command frame is queued;
                                     * 0: SRV_CMD_* frames each step, drained with fcu_can_tx */
} fcu_config_t;

typedef struct {
    uint64_t t_us;                   /* time of the last sample */
    float sig[FCU_N_SIG];            /* last sample, NaN where missing */
    float u_cmd_deg[FCU_N_SURF];     /* total surface commands sent (trim + flight code) */
    float surf_pos_deg[FCU_N_SURF];  /* positions reported by the servos */
    float phi_cmd_rad;
    float q_cmd_rad_s;
    uint8_t adapt;
    fcu_axes_telem_t axes;           /* theta norms, tracking errors, fault counts */
    fcu_counters_t counters;
    uint32_t flags;                  /* FCU_FLAG_*: faults declared now */
    uint64_t tick_us;                /* scheduler's time of the last fcu_tick (0 before the first) */
} fcu_status_t;

typedef struct {
    uint32_t id;
    uint8_t len;
    uint8_t data[8];
} fcu_can_frame_t;

/* Return values of fcu_can_rx. */
#define FCU_RX_OK 0           /* frame accepted (an IMU_TIME whose time stamp is refused too: time_stale) */
#define FCU_RX_STEPPED 1      /* the frame closed a sample set: the FCU stepped, commands are queued */
#define FCU_RX_BAD_ID (-1)
#define FCU_RX_BAD_LEN (-2)
#define FCU_RX_BAD_CRC (-3)
#define FCU_RX_REPEATED (-4)

/* Reset everything (controllers, counters, queues, parser state) and take cfg. Returns 0, or the number
 * of axes that refused the trim (outside the declared measurement or surface ranges): do not fly then. */
int fcu_init(const fcu_config_t *cfg);

/* One CAN frame from the bus. Cost: one decode, plus one step of both axes on IMU_TIME. */
int fcu_can_rx(uint32_t id, const uint8_t *data, uint8_t len);

/* Pop the next frame to send (servo commands). Returns 1 and fills *f, or 0 when the queue is empty. */
int fcu_can_tx(fcu_can_frame_t *f);

/* One datagram received on ground link 0 (MAVLink v2 parser): whole packets; one cut at the datagram's end
 * is a parse error, and nothing of it carries into the next call. Returns messages completed. */
uint32_t fcu_gcs_rx(const uint8_t *buf, size_t len);

/* Pop the next message to send on ground link 0, as one datagram: returns its length (0: none). */
size_t fcu_gcs_tx(uint8_t *buf, size_t cap);

/* The same on ground link `link` (< FCU_GCS_LINKS; another link: nothing done, 0 returned). A parameter
 * list requested on a link is sent as the link is drained, one PARAM_VALUE per call once its queue is
 * empty, so that it never fills the queue. */
uint32_t fcu_gcs_link_rx(uint32_t link, const uint8_t *buf, size_t len);
size_t fcu_gcs_link_tx(uint32_t link, uint8_t *buf, size_t cap);

/* Link 1 gets telemetry and is served only once enabled (fcu_init disables it); link 0 always is. */
void fcu_gcs_link_enable(uint32_t link, int enabled);

/* MAVLink 2 message signing on ground link `link` with the 32-byte secret key `key` (NULL: signing off, as
 * after fcu_init, which clears every key; a key set before fcu_init is forgotten by it). With a key the link
 * takes only messages signed with it (RADIO_STATUS excepted, as ArduPilot does: a radio's own report, unsigned)
 * and refuses, counting each by kind (gcs_unsigned, gcs_bad_signature, gcs_replay and link 1's gcs_out_*):
 * unsigned messages, messages signed with another key, and messages whose time stamp is not newer than the
 * last accepted one of their stream (sysid, compid, link id) or, for a new stream, more than 60 s older than the
 * link's own time stamp. Every message the link sends is signed (link id: the link's number) with a time stamp
 * that never goes back: t0 + the FCU's time (fcu_time_now_us: the later of the last sample's and the
 * scheduler's last tick's) in the signing unit of 10 us, raised to the newest time stamp accepted on the link
 * and by one per message sent. t0 is the time stamp of the FCU's time 0 (10 us since 2015-01-01 GMT, the
 * specification's epoch), which the scheduler gives as ArduPilot takes it from GPS time: 0 keeps the link's
 * bytes independent of the wall clock (the SIL's own station, link 0); the wall clock at the start for a
 * station that judges a new stream against its own clock (pymavlink, MAVProxy: link 1). Each link has its
 * own key, stream table and time stamp. Returns 0, or -1 for a link the FCU does not have (nothing done). */
int fcu_gcs_link_set_key(uint32_t link, const uint8_t *key, uint64_t t0);

/* Step on a sample given directly (the HIL path): sig in design units, NaN where missing. Returns 1 if the
 * FCU stepped, 0 if it refused the sample for its time stamp (time_stale): the first sample after
 * fcu_init is taken at any time; after it, t_us must be at least fcu_axes_period_us later than the last
 * accepted sample (more: stepped, the skipped periods counted in time_gap). The CAN path (IMU_TIME) does
 * the same with the frame's 32-bit TIME_US, unwrapped against the last accepted time (or fcu_tick's). */
int fcu_step_sample(uint64_t t_us, const float sig[FCU_N_SIG]);

/* The scheduler's tick: call once per sample period, after the period's frames (or sample) were handed
 * over, with the scheduler's time now_us (the time the period's sample is stamped with when on time).
 * Counts the sample periods that passed without an accepted sample (sample_missed), declares and clears
 * sensor loss, counts late samples. While the sensors are lost it queues a CRM_STATUS every FCU_STATUS_DIV
 * periods (the FCU takes no step, so nothing else reports). A time earlier than the last tick is ignored.
 * Cost: a few compares; queues at most two ground-link messages. */
void fcu_tick(uint64_t now_us);

/* The HIL transport's counters (separate-process mode), reported in CRM_STATUS. */
void fcu_hil_counted(uint32_t rx, uint32_t tx);

/* Datagrams of ground link `link` that its socket's kernel dropped since the socket was opened, as the
 * scheduler reads it (Linux SO_RXQ_OVFL, carried with each datagram received), reported in CRM_STATUS. */
void fcu_gcs_link_kernel_dropped(uint32_t link, uint32_t total);

/* The FCU's one way to count: *counter + n, saturating at UINT32_MAX. Every counter of fcu_counters_t is
 * incremented or added to with it, and so are the scheduler's own (fcu_main.c's HIL counts). */
void fcu_count_add(uint32_t *counter, uint64_t n);

/* Queue a CRM_STATUS and a SYS_STATUS on ground link 0 now (answer to a request; the CRM_STATUS's gcs_tx
 * counts both). */
void fcu_gcs_send_status(void);

/* CRM_STATUS packed for the HIL link (MAVLink channel 1) into buf, as one datagram: returns its length, or
 * 0 if cap is too small (MAVLINK_MAX_PACKET_LEN is enough). Sent by the caller, counted in hil_tx by it.
 * fcu_hil_status carries ground link 0's gcs_* counters, fcu_hil_status_link those of ground link `link`
 * (CRM_STATUS.link; another link: 0 returned). */
size_t fcu_hil_status(uint8_t *buf, size_t cap);
size_t fcu_hil_status_link(uint32_t link, uint8_t *buf, size_t cap);

/* Copy of the status. */
void fcu_get_status(fcu_status_t *s);

/* sizeof of the public types (FCU_SIZEOF_<TYPE> for fcu_<type>_t; 0 for another value), for bindings that
 * declare them again (cffi in ABI mode) to check that the library was built from this header. */
enum { FCU_SIZEOF_STATUS = 0, FCU_SIZEOF_CONFIG, FCU_SIZEOF_CAN_FRAME };
size_t fcu_sizeof(int which);

/* CRC-8/SAE-J1850 over the frame ID (low byte, high byte) and data[0..6]; the value for data[7]. */
uint8_t fcu_crc8(uint32_t id, const uint8_t *data);

#endif /* CRMGEN_FCU_H */

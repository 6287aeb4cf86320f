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
 * so a run is the same at any speed.
 * Faults are counted in fcu_counters_t, never printed.
 */
#ifndef CRMGEN_FCU_H
#define CRMGEN_FCU_H

#include <stddef.h>
#include <stdint.h>

#include "fcu_axes.h"

#define FCU_ABI 1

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
    uint32_t gcs_rx;          /* ground-link MAVLink messages received (parsed, CRC good) */
    uint32_t gcs_tx;          /* ground-link MAVLink messages queued for sending */
    uint32_t gcs_dropped;     /* ground-link messages not queued: queue full */
    uint32_t gcs_bad_setpoint;/* CRM_SETPOINT rejected (range or non-finite) */
    uint32_t hil_rx;          /* HIL messages received (separate-process mode) */
    uint32_t hil_tx;          /* HIL messages sent (separate-process mode) */
    uint32_t stale;           /* steps taken with a missing sensor group in the sample */
    uint32_t faults_lon;      /* fault count of the longitudinal flight code */
    uint32_t faults_lat;      /* fault count of the lateral flight code */
    uint32_t can_tx_dropped;  /* servo command frames not queued: queue full (not drained since last step) */
    uint32_t trim_refused;    /* axes whose flight code refused the configured trim (fcu_init): do not fly */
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
    fcu_counters_t c;
} fcu_status_t;

typedef struct {
    uint32_t id;
    uint8_t len;
    uint8_t data[8];
} fcu_can_frame_t;

/* Return values of fcu_can_rx. */
#define FCU_RX_OK 0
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

/* Bytes received on the ground link (any split; MAVLink v2 parser). Returns messages completed. */
uint32_t fcu_gcs_rx(const uint8_t *buf, size_t len);

/* Pop the next ground-link message to send, as one datagram: returns its length (0: none). */
size_t fcu_gcs_tx(uint8_t *buf, size_t cap);

/* Step on a sample given directly (the HIL path): sig in design units, NaN where missing. */
void fcu_step_sample(uint64_t t_us, const float sig[FCU_N_SIG]);

/* The HIL transport's counters (separate-process mode), reported in CRM_STATUS. */
void fcu_hil_counted(uint32_t rx, uint32_t tx);

/* Queue a CRM_STATUS on the ground link now (answer to a request; counts itself in gcs_tx). */
void fcu_gcs_send_status(void);

/* Copy of the status. */
void fcu_get_status(fcu_status_t *s);

/* sizeof of the public types (0: fcu_status_t, 1: fcu_config_t, 2: fcu_can_frame_t), for bindings that
 * declare them again (cffi in ABI mode) to check they agree with this header. */
size_t fcu_sizeof(int which);

/* CRC-8/SAE-J1850 over the frame ID (low byte, high byte) and data[0..6]; the value for data[7]. */
uint8_t fcu_crc8(uint32_t id, const uint8_t *data);

#endif /* CRMGEN_FCU_H */

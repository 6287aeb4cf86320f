/* The FCU's view of the generated controllers: one call steps every axis of the design.
 *
 * The implementation (build/sil/fcu_axes.c) is rendered by sil/build.py from sil/fcu/fcu_axes.c.j2 and
 * the codegen manifest: it maps the design's measured outputs, regulated outputs and inputs to the signals
 * below by name, converts to the back-end's number format (float32 or fixed) and calls P_step.
 */
#ifndef CRMGEN_FCU_AXES_H
#define CRMGEN_FCU_AXES_H

#include <stdint.h>

/* Sensor signals of a sample (design units: rad, rad/s; specific force ft/s^2; Mach). */
enum {
    FCU_SIG_P = 0, FCU_SIG_Q, FCU_SIG_R,
    FCU_SIG_PHI, FCU_SIG_THETA, FCU_SIG_PSI,
    FCU_SIG_AX, FCU_SIG_AY, FCU_SIG_AZ,
    FCU_SIG_ALPHA, FCU_SIG_BETA, FCU_SIG_MACH,
    FCU_N_SIG
};

/* Surfaces, in bus order. */
enum { FCU_SURF_ELEV = 0, FCU_SURF_AIL, FCU_SURF_RUD, FCU_N_SURF };

/* Set-points: roll angle (rad) and pitch rate (rad/s). */
enum { FCU_CMD_PHI = 0, FCU_CMD_Q, FCU_N_CMD };

#define FCU_MAX_AXES 4

typedef struct {
    uint32_t n_axes;
    float theta_norm[FCU_MAX_AXES];   /* ||Theta||_F per axis, in axis order of the manifest */
    float z_err[FCU_MAX_AXES];        /* z_cmd - z of the first regulated output per axis */
    uint32_t faults[FCU_MAX_AXES];    /* fault count of the flight code per axis */
} fcu_axes_telem_t;

/* P_init on every axis, and the trim the controllers work about: the sample's trim (subtracted before the
 * step) and the surfaces' trim (added to the flight code's perturbation commands, within the limits). */
int fcu_axes_init(const float y_trim[FCU_N_SIG], const float u_trim_deg[FCU_N_SURF]);
/* (returns the number of axes whose flight code refused the trim as outside its declared ranges; such an
 * axis flies about zero trim, and the caller must not fly it) */
/* P_reset_adaptation on every axis (and an ongoing fade ended). */
void fcu_axes_reset_adaptation(void);
/* A fade of Theta to 0 over `steps` steps (0: at once, as fcu_axes_reset_adaptation): each axis steps on as
 * it is (adaptation off: Theta held) and as a copy with Theta = 0; the commands blend linearly from the first
 * to the second, which replaces the first after the last step of the fade. fcu_axes_fade_cancel ends a fade
 * where it is (the first flies on, Theta held). */
void fcu_axes_fade_adaptation(uint32_t steps);
void fcu_axes_fade_cancel(void);
/* One step of every axis: sig[] the sample (NaN where missing), cmd[] set-points, adapt switch;
 * u_deg[] receives the total limited commands of the surfaces the axes drive (others untouched). */
void fcu_axes_step(const float sig[FCU_N_SIG], const float cmd[FCU_N_CMD], uint8_t adapt,
                   float u_deg[FCU_N_SURF]);
/* Declared range of each set-point (from the design's regulated outputs); a set-point outside is refused. */
extern const float fcu_axes_cmd_min[FCU_N_CMD];
extern const float fcu_axes_cmd_max[FCU_N_CMD];
/* The largest surface command (and position) the design's CAN database encodes, deg, per surface: the scale of
 * SRV_CMD_* CMD and SRV_FB_* POS is chosen from the design's travel (sil/build.py, bus_scale), so this bound lies
 * beyond every command the flight code can emit; fcu_can.c clamps to it only to keep the int16 conversion
 * defined. */
extern const float fcu_axes_can_cmd_max_deg[FCU_N_SURF];
/* Telemetry of the axes after the last step. */
void fcu_axes_telemetry(fcu_axes_telem_t *t);
/* Sample period of the flight code, us (every axis' P_PERIOD_us: they must agree). */
extern const uint32_t fcu_axes_period_us;
/* SHA-256 of the canonical design the flight code was generated from (the manifest's design_sha256), and
 * its back-end (0 float32, 1 fixed point): what the ground station reads as parameters. */
extern const uint8_t fcu_axes_design_sha256[32];
extern const uint8_t fcu_axes_numeric_fixed;
/* Index of the axes in the telemetry, by role: longitudinal and lateral (-1 if the design has none). */
extern const int fcu_axes_lon_index;
extern const int fcu_axes_lat_index;

#endif /* CRMGEN_FCU_AXES_H */

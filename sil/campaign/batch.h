/* The campaign batch step's interface: what batch.c (rendered from batch.c.j2 per design) defines and what
 * sil/campaign/cbatch.py loads with cffi. cbatch.py reads this header (generator/cdecl.py): the run struct,
 * the codes and the record's columns are declared here only.
 *
 * A vehicle (cb_vehicle_t) holds one flight computer's state; its layout depends on the design, so it is
 * opaque here: allocate cb_sizeof_vehicle() bytes per vehicle. Arrays are row-major, one row per vehicle.
 * No allocation; the caller owns every buffer.
 */
#ifndef CRMGEN_CB_BATCH_H
#define CRMGEN_CB_BATCH_H

#include <stddef.h>
#include <stdint.h>

typedef struct cb_vehicle cb_vehicle_t;

/* One call of cb_run: ticks [k0, k1) of n vehicles. */
typedef struct {
    uint32_t n;
    int32_t n_ticks, k0, k1, substeps, dmax, k_final;
    double dt_plant_s, rad, env_alpha_deg, env_beta_deg, limit_deg;
    const double *phi_cmd;    /* k1 - k0 set-points, rad */
    const double *q_cmd;      /* rad/s */
    const uint8_t *bias_on;   /* one per sensor signal: channel has a bias */
    const uint8_t *noise_on;  /* one per sensor signal: channel has noise */
} cb_run_t;

/* state[i] of a vehicle */
enum { CB_FLYING = 0, CB_ENDED = 1, CB_DONE = 2 };
/* code[i]: why a flight ended */
enum { CB_END_NONE = 0, CB_END_NONFINITE, CB_END_ALPHA, CB_END_BETA, CB_END_MODEL };
/* acc columns (double) and cnt columns (int64) of the record */
enum { CB_ACC_SQ = 0, CB_ACC_FIN, CB_ACC_Q, CB_ACC_ALPHA, CB_ACC_BETA, CB_ACC_SURF, CB_N_ACC };
enum { CB_CNT_N = 0, CB_CNT_FIN, CB_CNT_LIMIT, CB_CNT_ELEV, CB_N_CNT };

/* Bytes of one vehicle. */
size_t cb_sizeof_vehicle(void);

/* P_init and trim of every vehicle: y_trim n x signals, u_trim_deg n x 3 (as fcu_axes_init); refused[i]:
 * the axes of vehicle i whose flight code refused the trim (outside its declared ranges: do not fly it). */
void cb_init(cb_vehicle_t *v, uint32_t n, const float *y_trim, const float *u_trim_deg, uint8_t *refused);

/* One step of every vehicle's axes (as fcu_axes_step): sig n x signals, cmd n x set-points, adapt n;
 * u_deg n x 3 receives the total limited commands; theta_norm n x axes (||Theta||_F) and faults n x axes
 * (input faults of the flight code) are filled for the record. */
void cb_step(cb_vehicle_t *v, uint32_t n, const float *sig_all, const float *cmd_all, const uint8_t *adapt,
             float *u_all, float *theta_norm, uint32_t *faults);

/* Air data and specific force of every vehicle at its state and commands: aux n x the plant's aux outputs. */
void cb_plant_aux(uint32_t n, const double *x, const double *u, const double *P, double *aux);

/* The whole tick loop of a batch, ticks [c->k0, c->k1) of every vehicle still CB_FLYING (batch.c.j2 says
 * what one tick does); acc n x CB_N_ACC, cnt n x CB_N_CNT, theta and faults n x axes. */
void cb_run(const cb_run_t *c, cb_vehicle_t *veh, double *x_all, double *u_all, const double *P_all,
            double *aux_all, double *hist_all, const int32_t *delay, const double *bias_all,
            const double *sigma_all, const double *z_all, const uint8_t *adapt, const double *alpha0,
            uint8_t *state, int32_t *ended_k, int32_t *code, double *code_value, double *acc_all,
            int64_t *cnt_all, float *theta_all, uint32_t *faults_all);

#endif /* CRMGEN_CB_BATCH_H */

/* The GHV 6-DOF single-vehicle kernel (kernel.c): what its callers link against. kernel.py reads this header
 * for its cffi declarations (generator/cdecl.py); the campaign batch (sil/campaign/batch.c.j2) includes it
 * under its own prefix. State, command and parameter vectors are laid out as sil/plant/sixdof.py defines
 * (NSTATE states, 3 surface commands in deg, the parameters of sixdof.PARAMS).
 */
#ifndef CRMGEN_PLANT_KERNEL_H
#define CRMGEN_PLANT_KERNEL_H

/* Derivative of the state x under the commands u and parameters P into d; aux (may be 0) receives the air
 * data and specific force of sixdof.AUX. */
void ghv_derivative(const double *x, const double *u, const double *P, double *d, double *aux);

/* n RK4 steps of dt with the commands u held. Returns -1 when all were taken, else the number of steps
 * taken before the state left the model (x holds the last valid state). Cost: 4 n derivative evaluations. */
int ghv_step(double *x, const double *u, const double *P, double dt, int n);

#endif /* CRMGEN_PLANT_KERNEL_H */

/* GHV 6-DOF single-vehicle step: the C twin of sixdof.py (derivative, rk4_step, limit_actuators, lost),
 * written operation for operation in the same order, so that it gives the numpy batch's numbers to rounding
 * of the libm functions. Compiled by kernel.py through cffi (API mode) with -ffp-contract=off: no fused
 * multiply-adds, no fast-math. Parameter and state indices, and the atmosphere's constants, are #defined by
 * kernel.py from the Python definitions (one source of truth). Static memory only, no allocation.
 */
#include <math.h>

#include "kernel.h"

static double clipd(double v, double lo, double hi)
{
    /* numpy.clip(v, lo, hi) == minimum(maximum(v, lo), hi) */
    double w = v > lo ? v : lo;
    return w < hi ? w : hi;
}

static void ghv_atmosphere(double alt_ft, double *rho, double *a)
{
    static const double hb[ATM_N] = ATM_H_BASE;
    static const double tbs[ATM_N] = ATM_T_BASE;
    static const double pbs[ATM_N] = ATM_P_BASE;
    static const double lapses[ATM_N] = ATM_LAPSE;
    double z = clipd(alt_ft, ATM_ALT_MIN_FT, ATM_ALT_MAX_FT) * ATM_FT;
    double h = ATM_R_EARTH * z / (ATM_R_EARTH + z);
    int i = 0;
    int k;
    double tb, pb, lapse, dh, t, p;
    for (k = 1; k < ATM_N; ++k) {
        if (hb[k] <= h) {
            i = k;
        }
    }
    tb = tbs[i];
    pb = pbs[i];
    lapse = lapses[i];
    dh = h - hb[i];
    t = tb + lapse * dh;
    if (lapse == 0.0) {
        p = pb * exp(-ATM_G_M_R * dh / tb);
    } else {
        p = pb * pow(tb / t, ATM_G_M_R / lapse);
    }
    *rho = p / (ATM_R_AIR * t) / ATM_SLUG_FT3;
    *a = sqrt(ATM_GAMMA * ATM_R_AIR * t) / ATM_FT;
}

void ghv_derivative(const double *x, const double *u, const double *P, double *d, double *aux)
{
    const double m = P[P_mass], ixx = P[P_ixx], iyy = P[P_iyy], izz = P[P_izz], ixz = P[P_ixz];
    const double S = P[P_area], b = P[P_span], c = P[P_chord], g = P[P_gravity], T = P[P_thrust];
    const double lam = P[P_effectiveness], dx = P[P_dx_cg], sl = P[P_roll_scale];
    const double slc = P[P_roll_control_scale];
    const double vu = x[3], vv = x[4], vw = x[5];
    const double phi = x[6], theta = x[7], psi = x[8];
    const double p = x[9], q = x[10], r = x[11];
    const double de = x[12], da = x[13], dr = x[14];
    double V2, V, alpha, beta, altitude, rho, a, qbar, qS, half_v, ph, qh, rh;
    double CL_af, CL, CD, CY, Cl, Cm, Cn, ca, sa, X, Y, Z, Lm, Mm, Nm;
    double cph, sph, cth, sth, cps, sps, fx, fy, fz, qs_rc, gam, wn, zeta, pos_max, rate_max;
    int i;

    V2 = vu * vu + vv * vv + vw * vw;
    V = sqrt(V2);
    alpha = atan2(vw, vu);
    beta = asin(vv / V);
    altitude = -x[2];
    ghv_atmosphere(altitude, &rho, &a);
    qbar = 0.5 * rho * V2 * P[P_aero_on];
    qS = qbar * S;
    half_v = 0.5 / V;
    ph = p * b * half_v;
    qh = q * c * half_v;
    rh = r * b * half_v;

    CL_af = P[P_CL0] + P[P_CLa] * alpha + P[P_CLq] * qh;
    CL = CL_af + lam * (P[P_CLde] * de);
    CD = P[P_CD0] + P[P_KD] * (CL_af * CL_af);
    CY = P[P_CYb] * beta + P[P_CYp] * ph + P[P_CYr] * rh + lam * (P[P_CYda] * da + P[P_CYdr] * dr);
    Cl = sl * (P[P_Clb] * beta + P[P_Clp] * ph + P[P_Clr] * rh) + lam * (slc * (P[P_Clda] * da + P[P_Cldr] * dr));
    Cm = P[P_Cm0] + P[P_Cma] * alpha + P[P_Cmq] * qh + lam * (P[P_Cmde] * de);
    Cn = P[P_Cnb] * beta + P[P_Cnp] * ph + P[P_Cnr] * rh + lam * (P[P_Cnda] * da + P[P_Cndr] * dr);

    ca = cos(alpha);
    sa = sin(alpha);
    X = qS * (CL * sa - CD * ca);
    Y = qS * CY;
    Z = -qS * (CL * ca + CD * sa);
    Lm = qS * b * Cl;
    Mm = qS * c * Cm - dx * Z;
    Nm = qS * b * Cn + dx * Y;

    cph = cos(phi);
    sph = sin(phi);
    cth = cos(theta);
    sth = sin(theta);
    cps = cos(psi);
    sps = sin(psi);
    fx = (X + T) / m;
    fy = Y / m;
    fz = Z / m;

    d[0] = vu * (cth * cps) + vv * (sph * sth * cps - cph * sps) + vw * (cph * sth * cps + sph * sps);
    d[1] = vu * (cth * sps) + vv * (sph * sth * sps + cph * cps) + vw * (cph * sth * sps - sph * cps);
    d[2] = -vu * sth + vv * (sph * cth) + vw * (cph * cth);
    d[3] = fx - g * sth + r * vv - q * vw;
    d[4] = fy + g * (cth * sph) + p * vw - r * vu;
    d[5] = fz + g * (cth * cph) + q * vu - p * vv;
    qs_rc = q * sph + r * cph;
    d[6] = p + (sth / cth) * qs_rc;
    d[7] = q * cph - r * sph;
    d[8] = qs_rc / cth;
    gam = ixx * izz - ixz * ixz;
    d[9] = (izz * Lm + ixz * Nm + ixz * (ixx - iyy + izz) * (p * q) - (izz * (izz - iyy) + ixz * ixz) * (q * r)) / gam;
    d[10] = (Mm + (izz - ixx) * (p * r) - ixz * (p * p - r * r)) / iyy;
    d[11] = (ixz * Lm + ixx * Nm + (ixx * (ixx - iyy) + ixz * ixz) * (p * q) - ixz * (ixx - iyy + izz) * (q * r)) / gam;

    wn = P[P_act_wn];
    zeta = P[P_act_zeta];
    pos_max = P[P_act_pos_max];
    rate_max = P[P_act_rate_max];
    for (i = 0; i < 3; ++i) {
        double cmd = clipd(u[i], -pos_max, pos_max);
        double rate_dem = clipd((wn / (2.0 * zeta)) * (cmd - x[12 + i]), -rate_max, rate_max);
        d[12 + i] = x[15 + i];
        d[15 + i] = (2.0 * zeta * wn) * (rate_dem - x[15 + i]);
    }
    if (aux != 0) {
        aux[0] = alpha;
        aux[1] = beta;
        aux[2] = V;
        aux[3] = V / a;
        aux[4] = qbar;
        aux[5] = fx;
        aux[6] = fy;
        aux[7] = fz;
        aux[8] = altitude;
    }
}

static void limit_actuators(double *x, const double *P)
{
    const double pos_max = P[P_act_pos_max], rate_max = P[P_act_rate_max];
    int i;
    for (i = 0; i < 3; ++i) {
        int hi = x[12 + i] >= pos_max;
        int lo = x[12 + i] <= -pos_max;
        if (hi) {
            x[12 + i] = pos_max;
        }
        if (lo) {
            x[12 + i] = -pos_max;
        }
        if ((hi && x[15 + i] > 0.0) || (lo && x[15 + i] < 0.0)) {
            x[15 + i] = 0.0;
        }
        x[15 + i] = clipd(x[15 + i], -rate_max, rate_max);
    }
}

static int is_lost(const double *x)
{
    int i;
    double alt = -x[2];
    for (i = 0; i < NSTATE; ++i) {
        if (!isfinite(x[i])) {
            return 1;
        }
    }
    return fabs(x[7]) > THETA_LOST_RAD || alt < ATM_ALT_MIN_FT || alt > ATM_ALT_MAX_FT;
}

/* n RK4 steps of dt with the commands u held (kernel.h). */
int ghv_step(double *x, const double *u, const double *P, double dt, int n)
{
    double k1[NSTATE], k2[NSTATE], k3[NSTATE], k4[NSTATE], xt[NSTATE], xn[NSTATE];
    int s, i;
    for (s = 0; s < n; ++s) {
        ghv_derivative(x, u, P, k1, 0);
        for (i = 0; i < NSTATE; ++i) {
            xt[i] = x[i] + (0.5 * dt) * k1[i];
        }
        ghv_derivative(xt, u, P, k2, 0);
        for (i = 0; i < NSTATE; ++i) {
            xt[i] = x[i] + (0.5 * dt) * k2[i];
        }
        ghv_derivative(xt, u, P, k3, 0);
        for (i = 0; i < NSTATE; ++i) {
            xt[i] = x[i] + dt * k3[i];
        }
        ghv_derivative(xt, u, P, k4, 0);
        for (i = 0; i < NSTATE; ++i) {
            xn[i] = x[i] + (dt / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        limit_actuators(xn, P);
        if (is_lost(xn)) {
            return s;
        }
        for (i = 0; i < NSTATE; ++i) {
            x[i] = xn[i];
        }
    }
    return -1;
}

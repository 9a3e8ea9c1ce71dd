/* pmplan_model.c: the public functions of pmplan_model.h over the CasADi-generated code. */
#include <math.h>
#include <stddef.h>

#include "pmplan_model.h"
#include "pmplan_model_gen.h"
#include "pmplan_sizes.h"

static int all_finite(const double *v, int n) {
    for (int i = 0; i < n; ++i)
        if (!isfinite(v[i])) return 0;
    return 1;
}

static double *or_scratch(double *p, double *scratch) { return p ? p : scratch; }

int pmplan_inverse_kinematics(const double eta[3], double q[3], double P[3], double R[9],
                              double *det_Jq) {
    double w[PMPLAN_CG_KINEMATICS_SZ_W + 1], sP[3], sR[9], sdet;
    casadi_int iw[PMPLAN_CG_KINEMATICS_SZ_IW + 1];
    const double *arg[PMPLAN_CG_KINEMATICS_SZ_ARG] = {eta};
    double *p = or_scratch(P, sP), *r = or_scratch(R, sR), *d = or_scratch(det_Jq, &sdet);
    double *res[PMPLAN_CG_KINEMATICS_SZ_RES] = {q, p, r, d};
    if (pmplan_cg_kinematics(arg, res, iw, w, 0)) return PMPLAN_BAD_POSE;
    return all_finite(q, 3) && all_finite(p, 3) && all_finite(r, 9) && isfinite(*d)
               ? PMPLAN_OK
               : PMPLAN_BAD_POSE;
}

int pmplan_actuator_rates(const double eta[3], const double eta_d[3], const double eta_dd[3],
                          double q_d[3], double q_dd[3]) {
    double w[PMPLAN_CG_RATES_SZ_W + 1], s1[3], s2[3];
    casadi_int iw[PMPLAN_CG_RATES_SZ_IW + 1];
    const double *arg[PMPLAN_CG_RATES_SZ_ARG] = {eta, eta_d, eta_dd};
    double *a = or_scratch(q_d, s1), *b = or_scratch(q_dd, s2);
    double *res[PMPLAN_CG_RATES_SZ_RES] = {a, b};
    if (pmplan_cg_rates(arg, res, iw, w, 0)) return PMPLAN_BAD_POSE;
    return all_finite(a, 3) && all_finite(b, 3) ? PMPLAN_OK : PMPLAN_BAD_POSE;
}

int pmplan_inverse_dynamics(const double eta[3], const double eta_d[3], const double eta_dd[3],
                            double f[3]) {
    double w[PMPLAN_CG_INVERSE_DYNAMICS_SZ_W + 1];
    casadi_int iw[PMPLAN_CG_INVERSE_DYNAMICS_SZ_IW + 1];
    const double *arg[PMPLAN_CG_INVERSE_DYNAMICS_SZ_ARG] = {eta, eta_d, eta_dd};
    double *res[PMPLAN_CG_INVERSE_DYNAMICS_SZ_RES] = {f};
    if (pmplan_cg_inverse_dynamics(arg, res, iw, w, 0)) return PMPLAN_BAD_POSE;
    return all_finite(f, 3) ? PMPLAN_OK : PMPLAN_BAD_POSE;
}

long pmplan_inverse_dynamics_batch(long n, const double *eta, const double *eta_d,
                                   const double *eta_dd, double *f) {
    long bad = 0;
    for (long k = 0; k < n; ++k)
        bad += pmplan_inverse_dynamics(eta + 3 * k, eta_d + 3 * k, eta_dd + 3 * k, f + 3 * k);
    return bad;
}

int pmplan_joint_reactions(const double eta[3], const double eta_d[3], const double eta_dd[3],
                           double W[54], double deflection[2], double twist[2],
                           double *compat_det) {
    double w[PMPLAN_CG_REACTIONS_SZ_W + 1], s1[2], s2[2], s3;
    casadi_int iw[PMPLAN_CG_REACTIONS_SZ_IW + 1];
    const double *arg[PMPLAN_CG_REACTIONS_SZ_ARG] = {eta, eta_d, eta_dd};
    double *a = or_scratch(deflection, s1), *b = or_scratch(twist, s2);
    double *c = or_scratch(compat_det, &s3);
    double *res[PMPLAN_CG_REACTIONS_SZ_RES] = {W, a, b, c};
    if (pmplan_cg_reactions(arg, res, iw, w, 0)) return PMPLAN_BAD_POSE;
    return all_finite(W, 54) && all_finite(a, 2) && all_finite(b, 2) && isfinite(*c)
               ? PMPLAN_OK
               : PMPLAN_BAD_POSE;
}

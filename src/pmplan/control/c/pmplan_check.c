/* pmplan_check: compare the library with the Python model's outputs in a reference file.
 *
 *   ./pmplan_check reference.txt [tol]
 *
 * reference.txt (written by pmplan): comment lines starting with '#', then "n m", then n
 * rows of m numbers: eta(3) eta_d(3) eta_dd(3), then q(3) P(3) R(9) det_Jq(1) q_d(3)
 * q_dd(3) f(3) W(54) deflection(2) twist(2) compat_det(1). For each group prints
 * "group NAME ERR": the largest over the states of |C - ref|_inf / |ref|_inf.
 * Exit status 0 if every ERR <= tol (default 1e-12), 1 otherwise, 2 for a bad file. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "pmplan_model.h"

#define N_GROUPS 11
#define N_OUT 84
static const char *NAMES[N_GROUPS] = {"q",   "P", "R", "det_Jq",     "q_d",   "q_dd",
                                      "f",   "W", "deflection", "twist", "compat_det"};
static const int SIZES[N_GROUPS] = {3, 3, 9, 1, 3, 3, 3, 54, 2, 2, 1};

static int evaluate(const double *x, double *y) {
    const double *e = x, *ed = x + 3, *edd = x + 6;
    int bad = pmplan_inverse_kinematics(e, y, y + 3, y + 6, y + 15);
    bad |= pmplan_actuator_rates(e, ed, edd, y + 16, y + 19);
    bad |= pmplan_inverse_dynamics(e, ed, edd, y + 22);
    bad |= pmplan_joint_reactions(e, ed, edd, y + 25, y + 79, y + 81, y + 83);
    return bad;
}

int main(int argc, char **argv) {
    if (argc < 2) {
        fprintf(stderr, "usage: %s reference.txt [tol]\n", argv[0]);
        return 2;
    }
    double tol = argc > 2 ? atof(argv[2]) : 1e-12;
    FILE *fh = fopen(argv[1], "r");
    if (!fh) {
        fprintf(stderr, "%s: cannot open\n", argv[1]);
        return 2;
    }
    int c;
    while ((c = fgetc(fh)) == '#')
        while ((c = fgetc(fh)) != '\n' && c != EOF) {
        }
    ungetc(c, fh);
    long n, m;
    if (fscanf(fh, "%ld %ld", &n, &m) != 2 || m != 9 + N_OUT || n < 1) {
        fprintf(stderr, "%s: expected a header \"n %d\"\n", argv[1], 9 + N_OUT);
        return 2;
    }
    double err[N_GROUPS] = {0};
    long bad_states = 0;
    for (long k = 0; k < n; ++k) {
        double row[9 + N_OUT], y[N_OUT];
        for (long j = 0; j < m; ++j)
            if (fscanf(fh, "%lf", &row[j]) != 1) {
                fprintf(stderr, "%s: row %ld: expected %ld numbers\n", argv[1], k + 1, m);
                return 2;
            }
        bad_states += evaluate(row, y) != PMPLAN_OK;
        const double *ref = row + 9;
        for (int g = 0, off = 0; g < N_GROUPS; off += SIZES[g], ++g) {
            double dmax = 0.0, rmax = 0.0;
            for (int i = off; i < off + SIZES[g]; ++i) {
                dmax = fmax(dmax, fabs(y[i] - ref[i]));
                rmax = fmax(rmax, fabs(ref[i]));
            }
            double e = rmax > 0.0 ? dmax / rmax : dmax;
            if (!(e <= err[g])) err[g] = isnan(e) ? INFINITY : fmax(err[g], e);
        }
    }
    fclose(fh);
    int fail = bad_states != 0;
    printf("states %ld bad_pose %ld\n", n, bad_states);
    for (int g = 0; g < N_GROUPS; ++g) {
        printf("group %s %.3e\n", NAMES[g], err[g]);
        fail |= !(err[g] <= tol);
    }
    printf("%s (tolerance %.1e relative)\n", fail ? "FAILED" : "passed", tol);
    return fail;
}

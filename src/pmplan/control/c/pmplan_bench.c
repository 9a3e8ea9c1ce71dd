/* pmplan_bench: time per state of pmplan_inverse_dynamics on one core.
 *
 *   ./pmplan_bench [n_states] [repeats]
 *
 * Evaluates n_states (default 10000) seeded states (a fixed linear congruential sequence
 * in a box around the workspace centre) `repeats` times (default 50) and prints
 * "inverse_dynamics_ns_per_state MEDIAN MIN" over the repeats, and a checksum. */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "pmplan_model.h"

static double uniform(unsigned long long *s) {
    *s = *s * 6364136223846793005ULL + 1442695040888963407ULL;
    return (double)(*s >> 11) / 9007199254740992.0;
}

static int cmp(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

int main(int argc, char **argv) {
    long n = argc > 1 ? atol(argv[1]) : 10000;
    int reps = argc > 2 ? atoi(argv[2]) : 50;
    if (n < 1 || reps < 1) return 2;
    double *e = malloc(sizeof(double) * 3 * n), *ed = malloc(sizeof(double) * 3 * n);
    double *edd = malloc(sizeof(double) * 3 * n), *f = malloc(sizeof(double) * 3 * n);
    double *t = malloc(sizeof(double) * reps);
    unsigned long long s = 12345;
    /* poses of the paper trajectory's range: z in [0.02, 0.08] m, angles in +-0.17 rad */
    for (long k = 0; k < n; ++k) {
        e[3 * k] = 0.02 + 0.06 * uniform(&s);
        e[3 * k + 1] = 0.34 * (uniform(&s) - 0.5);
        e[3 * k + 2] = 0.34 * (uniform(&s) - 0.5);
        for (int i = 0; i < 3; ++i) {
            ed[3 * k + i] = (i ? 1.3 : 0.2) * (2.0 * uniform(&s) - 1.0);
            edd[3 * k + i] = (i ? 10.0 : 1.5) * (2.0 * uniform(&s) - 1.0);
        }
    }
    double checksum = 0.0;
    long bad = 0;
    for (int r = 0; r < reps; ++r) {
        struct timespec a, b;
        clock_gettime(CLOCK_MONOTONIC, &a);
        bad = pmplan_inverse_dynamics_batch(n, e, ed, edd, f);
        clock_gettime(CLOCK_MONOTONIC, &b);
        t[r] = ((b.tv_sec - a.tv_sec) * 1e9 + (b.tv_nsec - a.tv_nsec)) / (double)n;
        checksum += f[0] + f[3 * n - 1];
    }
    qsort(t, reps, sizeof(double), cmp);
    printf("inverse_dynamics_ns_per_state %.1f %.1f\n", t[reps / 2], t[0]);
    printf("states %ld repeats %d bad_pose %ld checksum %.17g\n", n, reps, bad, checksum);
    free(e), free(ed), free(edd), free(f), free(t);
    return bad != 0;
}

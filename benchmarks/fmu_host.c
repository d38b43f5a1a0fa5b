/* A tiny rig-like host for the FMU's C model (benchmarks/bench_fmu.py): the exported start
 * values, then N communication steps of berth_advance, each timed with CLOCK_MONOTONIC.
 * Prints the wall time per step in ns, one a line. Build with the FMU's sources/:
 *   cc -O2 -ffp-contract=off -I sources fmu_host.c sources/berth_model.c -lm */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "berth_config.h"
#include "berth_model.h"

int main(int argc, char **argv) {
    long n = argc > 1 ? atol(argv[1]) : 100000;
    static double p[BERTH_N_PARAMS], y[BERTH_N_STATE], k1[BERTH_N_STATE];
    static double work[4][BERTH_N_STATE];
    long *ns = malloc(sizeof(long) * (size_t)n);
    memcpy(p, BERTH_P_START, sizeof p);
    memcpy(y, BERTH_X0_START, sizeof y);
    if (ns == NULL || berth_fill_derived(p) != 0) return 1;
    int mode = berth_start(y, p, NULL, k1);
    for (long i = 0; i < n; i++) {
        struct timespec a, b;
        clock_gettime(CLOCK_MONOTONIC, &a);
        mode = berth_advance(y, k1, p, mode, BERTH_STEP_START, BERTH_SUBSTEPS_START, NULL, work);
        clock_gettime(CLOCK_MONOTONIC, &b);
        ns[i] = (b.tv_sec - a.tv_sec) * 1000000000L + (b.tv_nsec - a.tv_nsec);
    }
    for (long i = 0; i < n; i++) printf("%ld\n", ns[i]);
    fprintf(stderr, "final mode %d, ee_z displacement %.17g\n", mode, y[BERTH_Y_Q3 + 2]);
    free(ns);
    return 0;
}

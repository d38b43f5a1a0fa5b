/* A tiny rig-like host for the FMU's C model (benchmarks/bench_fmu.py): the exported start
 * values, then N communication steps of berth_advance, each timed with CLOCK_MONOTONIC.
 * Prints the wall time per step in ns, one a line. With a second argument "rt" the loop runs
 * as a rig's task, as `berth realtime --rt` does: pinned to the last CPU it may use, its
 * memory locked, under SCHED_FIFO 80; each refusal is one line on stderr and the loop goes on;
 * it then leaves the CPU for 50 ms (untimed) after each 0.4 s of steps, as berthcli/realtime.py
 * does, below the 0.95 s a second Linux lets a real-time task run before throttling it.
 * Build with the FMU's sources/:
 *   cc -O2 -ffp-contract=off -I sources fmu_host.c sources/berth_model.c -lm */
#define _GNU_SOURCE
#include <errno.h>
#include <sched.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <time.h>

#include "berth_config.h"
#include "berth_model.h"

#define RT_PRIORITY 80

static void realtime_task(void) {
    cpu_set_t allowed, one;
    if (sched_getaffinity(0, sizeof allowed, &allowed) == 0) {
        int last = -1;
        for (int c = 0; c < CPU_SETSIZE; c++)
            if (CPU_ISSET(c, &allowed)) last = c;
        CPU_ZERO(&one);
        CPU_SET(last, &one);
        if (sched_setaffinity(0, sizeof one, &one) != 0)
            fprintf(stderr, "refused: CPU %d (%s)\n", last, strerror(errno));
    }
    if (mlockall(MCL_CURRENT | MCL_FUTURE) != 0)
        fprintf(stderr, "refused: locked memory (%s)\n", strerror(errno));
    struct sched_param sp = {.sched_priority = RT_PRIORITY};
    if (sched_setscheduler(0, SCHED_FIFO, &sp) != 0)
        fprintf(stderr, "refused: SCHED_FIFO %d (%s)\n", RT_PRIORITY, strerror(errno));
}

int main(int argc, char **argv) {
    long n = argc > 1 ? atol(argv[1]) : 100000;
    static double p[BERTH_N_PARAMS], y[BERTH_N_STATE], k1[BERTH_N_STATE];
    static double work[4][BERTH_N_STATE];
    long *ns = malloc(sizeof(long) * (size_t)n);
    memcpy(p, BERTH_P_START, sizeof p);
    memcpy(y, BERTH_X0_START, sizeof y);
    if (ns == NULL || berth_fill_derived(p, y) != 0) return 1;
    memset(ns, 0, sizeof(long) * (size_t)n); /* touched before the loop: no page fault in it */
    int rt = argc > 2 && strcmp(argv[2], "rt") == 0;
    if (rt) realtime_task();
    int mode = berth_start(y, p, NULL, k1);
    struct timespec burst, rest = {0, 50000000L};
    clock_gettime(CLOCK_MONOTONIC, &burst);
    for (long i = 0; i < n; i++) {
        struct timespec a, b;
        clock_gettime(CLOCK_MONOTONIC, &a);
        mode = berth_advance(y, k1, p, mode, BERTH_STEP_START, BERTH_SUBSTEPS_START, NULL, work);
        clock_gettime(CLOCK_MONOTONIC, &b);
        ns[i] = (b.tv_sec - a.tv_sec) * 1000000000L + (b.tv_nsec - a.tv_nsec);
        if (rt && (b.tv_sec - burst.tv_sec) * 1000000000L + (b.tv_nsec - burst.tv_nsec)
                      > 400000000L) {
            nanosleep(&rest, NULL);
            clock_gettime(CLOCK_MONOTONIC, &burst);
        }
    }
    for (long i = 0; i < n; i++) printf("%ld\n", ns[i]);
    fprintf(stderr, "final mode %d, ee_z displacement %.17g\n", mode, y[BERTH_Y_Q3 + 2]);
    free(ns);
    return 0;
}

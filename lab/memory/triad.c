/* Streaming bandwidth against working-set size: a[i] += s * b[i] over two arrays that
 * together hold the given number of MB, best of several passes, in GB/s (bytes read and
 * written). Shows where this machine's caches end for a pass that streams the particle
 * arrays (docs/PERFORMANCE.md, "Cost against N").
 *
 *   gcc -O2 -o /tmp/triad lab/memory/triad.c
 *   for mb in 1 4 16 26 50 105 200 400; do /tmp/triad $mb; done
 */
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

static double now(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

int main(int argc, char **argv) {
    if (argc != 2 || atol(argv[1]) <= 0) {
        fprintf(stderr, "usage: triad MB (working set, both arrays together)\n");
        return 2;
    }
    size_t mb = (size_t)atol(argv[1]);
    size_t n = mb * 1024 * 1024 / 8 / 2;
    double *a = malloc(n * sizeof *a), *b = malloc(n * sizeof *b);
    if (!a || !b) {
        fprintf(stderr, "triad: cannot allocate %zu MB\n", mb);
        return 1;
    }
    for (size_t i = 0; i < n; i++) {
        a[i] = (double)i;
        b[i] = 1.0;
    }
    int passes = (int)(2000 / mb) + 3;
    double best = 1e30;
    for (int r = 0; r < passes; r++) {
        double t = now();
        for (size_t i = 0; i < n; i++) a[i] += 0.001 * b[i];
        t = now() - t;
        if (t < best) best = t;
    }
    /* a[1] printed so that the loop is not optimised away. */
    printf("%zu MB: %.1f GB/s (check %g)\n", mb, 3.0 * n * 8 / best / 1e9, a[1]);
    free(a);
    free(b);
    return 0;
}

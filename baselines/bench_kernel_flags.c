/* The compiled loops alone, no Python: the exact step of N columns (plant_column,
 * mt_gym/plant/_kernel_core.h) and the whole task loop (task_block,
 * mt_gym/envs/_kernel/task_core.h), each run R times back to back, in millions of columns per
 * second. Built and run by baselines/bench_kernel_flags.py with several compiler flag sets; the
 * plant's and task's constants come from a file it writes (CompiledTask.constants). */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "task_core.h"

#ifndef N
#define N 4096
#endif

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

static double P[P_SIZE + T_SIZE];
static double x[6 * N], y[6 * N], costs[3 * N], reward[N], charge[N], a1[N], a2[N], st[N];
static float obs[6 * N];
static int rs[N];
static int64_t steps[N], steps_out[N];
static unsigned char te[N], tr[N], dn[N];

/* noinline: each loop is its own function, so that its code can be read apart (objdump) */
__attribute__((noinline)) void plant_all(void)
{
    int near = 0;
    _Pragma("GCC ivdep") for (long i = 0; i < N; i++)
        plant_column(P, NULL, 0, x, y, N, i, clip01(a1[i]), clip01(a2[i]), 0, 0, &near);
}

__attribute__((noinline)) int task_all(int64_t limit)
{
    int bad = 0;
    for (long b = 0; b < N; b += TASK_BLOCK)
        bad += task_block(P, x + b, a1 + b, a2 + b, rs + b, st + b, steps + b, steps_out + b,
                          limit, y + b, obs + b, costs + b, reward + b, charge + b, te + b,
                          tr + b, dn + b, N, TASK_BLOCK);
    return bad;
}

int main(int argc, char **argv)
{
    if (argc != 4)
        return 2;
    FILE *f = fopen(argv[1], "r");
    for (int i = 0; f && i < P_SIZE + T_SIZE; i++)
        if (fscanf(f, "%lf", &P[i]) != 1)
            return 3;
    int R = atoi(argv[2]);
    int64_t limit = atoll(argv[3]);
    srand(1);
    for (int i = 0; i < N; i++) {  /* starts within 1 cm, random excitations */
        x[i] = 0.02 * (rand() / (double)RAND_MAX - 0.5);
        a1[i] = rand() / (double)RAND_MAX;
        a2[i] = rand() / (double)RAND_MAX;
    }
    double t = now();
    for (int r = 0; r < R; r++)
        plant_all();
    double plant = now() - t;
    t = now();
    int bad = 0;
    for (int r = 0; r < R; r++)
        bad += task_all(limit);
    double task = now() - t;
    printf("%.2f %.2f %d\n", R * (double)N / plant / 1e6, R * (double)N / task / 1e6, bad);
    return 0;
}

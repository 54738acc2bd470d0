/* The regulation task on the exact step, one sub-env per column: what the envs' compiled step
 * (task.c) does after the plant's step (mt_gym/plant/_kernel_core.h), and what the speed
 * ceiling of `mt-gym bench-env` (mt_gym/_speed_loop.c) runs back to back. The numpy step of the
 * envs (mt_gym/envs/columns.py, NumpyTask) does the same operations in the same order.
 *
 * The task's constants follow the plant's (P_SIZE doubles, then T_SIZE: see
 * mt_gym/envs/columns.py, CompiledTask). The bit-for-bit rules are the plant's.
 */
#ifndef MT_GYM_TASK_CORE_H
#define MT_GYM_TASK_CORE_H

#include "../../plant/_kernel_core.h"

/* Layout of the task constants that follow the plant's (mt_gym/envs/columns.py, CompiledTask). */
enum {
    T_SCALE = 0,    /* reciprocals of the observation scales of x̃1, x2, F1, F2 */
    T_REGION = 4,   /* error_low, error_high, max_speed, max_force1, max_force2 */
    T_WEIGHT = 9,   /* w_e / e_s^2, w_v / v_s^2, w_u */
    T_HIGH = 12,    /* upper observation bounds, 6 (lower: -high, activations 0) */
    T_CHARGE = 18,  /* w_e: the termination charge per step left (EnvConfig.termination_cost) */
    T_RESET = 19,   /* the error's observation scale, which a reset observation divides by */
    T_SIZE = 20,
};


/* sin's Taylor coefficients -1/23!, 1/21!, ..., -1/3! and cos's -1/22!, 1/20!, ..., -1/2! in
 * r^2, highest first, for Horner's rule (sin r = r + r r^2 p_s(r^2), cos r = 1 + r^2 p_c(r^2)) */
static const double SIN_SERIES[11] = {
    -1.0 / 25852016738884976640000.0, 1.0 / 51090942171709440000.0,
    -1.0 / 121645100408832000.0, 1.0 / 355687428096000.0, -1.0 / 1307674368000.0,
    1.0 / 6227020800.0, -1.0 / 39916800.0, 1.0 / 362880.0, -1.0 / 5040.0, 1.0 / 120.0,
    -1.0 / 6.0,
};
static const double COS_SERIES[11] = {
    -1.0 / 1124000727777607680000.0, 1.0 / 2432902008176640000.0, -1.0 / 6402373705728000.0,
    1.0 / 20922789888000.0, -1.0 / 87178291200.0, 1.0 / 479001600.0, -1.0 / 3628800.0,
    1.0 / 40320.0, -1.0 / 720.0, 1.0 / 24.0, -1.0 / 2.0,
};

/* sin x and cos x as mt_gym.portable.sin and cos, operation for operation: x = k pi/2 + r
 * (Cody and Waite, pi/2 in three parts of 33 bits: exact products for |k| < 2^20), then the
 * Taylor series of sin r to r^23 and cos r to r^22 on |r| <= pi/4 (truncation below 2e-25),
 * and the quadrant k mod 4. Arithmetic only: the C library's sin and cos have FMA versions
 * chosen at load time, which round differently. */
KERNEL_INLINE void kernel_sincos(double x, double *sin_x, double *cos_x)
{
    const double shifter = 0x1.8p52;
    double t = x * 6.36619772367581382433e-01 + shifter;
    double k = t - shifter;
    double r = ((x - k * 1.57079632673412561417e+00) - k * 6.07710050630396597660e-11)
               - k * 2.02226624871116645580e-21;
    double r2 = r * r;
    double ps = SIN_SERIES[0], pc = COS_SERIES[0];
    for (int i = 1; i < 11; i++) {
        ps = ps * r2 + SIN_SERIES[i];
        pc = pc * r2 + COS_SERIES[i];
    }
    double s = r + r * (r2 * ps), c = 1.0 + r2 * pc;
    switch ((int)((int64_t)k & 3)) {
    case 0: *sin_x = s, *cos_x = c; break;
    case 1: *sin_x = c, *cos_x = -s; break;
    case 2: *sin_x = -s, *cos_x = -c; break;
    default: *sin_x = -c, *cos_x = s; break;
    }
}


KERNEL_INLINE double clip01(double a)
{
    a = a < 0.0 ? 0.0 : a;
    return a > 1.0 ? 1.0 : a;
}

/* One sub-env of the plain task, as the vector env steps it: clip the action, take the exact
 * step, count the step, then termination, truncation after `limit` steps, the cost terms of
 * mt_gym.task.cost_terms in their order, the reward without the termination charge, and the
 * float32 observation (clipped to its space only when terminated, as the single env does).
 * Where `restart` (NEXT_STEP autoreset) the step is discarded: the column restarts at rest from
 * the error `start`, with zero costs, reward and flags, and its step count 0. Returns 1 where
 * an action is not finite (a * 0 is NaN), else 0, for the caller's check. P: plant then task
 * constants.
 *
 * Column i of the (6, ld) arrays x, y and (3, ld) costs; the flags, the count of nearly equal
 * rates (gap_psi) and the observation go to entry j of a block's own arrays (obs: rows `ob`
 * apart, in double: task_block casts it), since a loop's vector width follows its narrowest
 * type: with the bytes of `terminated` and the floats of `obs` in it, gcc vectorises this body
 * 32 columns at a time on AVX2 and spills most of its registers (a third slower). */
KERNEL_INLINE int task_column(const double *restrict P, const double *restrict x,
                              double a1, double a2, int restart, double start,
                              const int64_t *restrict steps, int64_t *restrict steps_out,
                              int64_t limit, double *restrict y, double *restrict costs,
                              double *restrict reward, long ld, long i,
                              double *restrict obs, long ob, int *restrict term,
                              int *restrict trunc, int *restrict near, long j, const int stable)
{
    const double *T = P + P_SIZE;
    int bad = (a1 * 0.0 == 0.0) & (a2 * 0.0 == 0.0) ? 0 : 1;
    double keep = (double)(1 - restart);  /* not a byte compare: AVX-512F has none */
    double u1 = clip01(a1) * keep;
    double u2 = clip01(a2) * keep;
    int close = 0;
    plant_column(P, NULL, 0, x, y, ld, i, u1, u2, 0, stable, &close);
    near[j] = close;
    int64_t k = (steps[i] + 1) * (1 - restart);
    steps_out[i] = k;
    double e = y[i], v = y[ld + i], f1 = y[2 * ld + i], f2 = y[3 * ld + i];
    double va = v < 0.0 ? -v : v, f1a = f1 < 0.0 ? -f1 : f1, f2a = f2 < 0.0 ? -f2 : f2;
    int inside = (T[T_REGION] <= e) & (e <= T[T_REGION + 1]) & (va <= T[T_REGION + 2])
                 & (f1a <= T[T_REGION + 3]) & (f2a <= T[T_REGION + 4]);
    inside |= restart;
    term[j] = !inside;
    trunc[j] = k >= limit;  /* as TimeLimit: even if terminated */
    double ce = e * e;
    ce *= T[T_WEIGHT];
    double cv = v * v;
    cv *= T[T_WEIGHT + 1];
    double cu = u1 * u1;
    cu += u2 * u2;
    cu *= T[T_WEIGHT + 2];
    costs[i] = restart ? 0.0 : ce;
    costs[ld + i] = restart ? 0.0 : cv;
    costs[2 * ld + i] = restart ? 0.0 : cu;
    reward[i] = restart ? 0.0 : -((ce + cv) + cu);
    y[i] = restart ? start : e;
    for (int r = 1; r < 6; r++)
        y[r * ld + i] = restart ? 0.0 : y[r * ld + i];
    double o[6];
    for (int r = 0; r < 6; r++)  /* a restart's error: task_block divides it, as reset does */
        o[r] = r < 4 ? y[r * ld + i] * T[T_SCALE + r] : y[r * ld + i];
    for (int r = 0; r < 6; r++) {
        double hi = T[T_HIGH + r], lo = r < 4 ? -hi : 0.0;
        double c = o[r] != o[r] ? 0.0 : o[r];  /* to_observation: a diverged entry maps to its bound */
        c = c < lo ? lo : c;
        c = c > hi ? hi : c;
        obs[r * ob + j] = inside ? o[r] : c;  /* cast to float32 by task_block */
    }
    return bad;
}

/* Columns a block of task_block holds in its own arrays (some 20 kB of stack: L1). */
enum { TASK_BLOCK = 256 };

/* task_column over columns [0, m), m <= TASK_BLOCK, of arrays whose rows are ld apart, with
 * the two excitations of the actions as doubles (a1, a2: one array each, since a loop that
 * reads them interleaved does not vectorise on SSE2), the restart flags as ints and the
 * restarts' start errors: the quotient form of ψ first, then the columns with nearly equal
 * rates again with the series (gap_psi), so that each column's bits are the same in any batch;
 * then the flags as bytes (done = terminated | truncated) and the observation as float32
 * (6, ld); last, where a column terminated, the termination charge w_e max(limit - steps, 0)
 * (into charge, and off the reward: EnvConfig.termination_cost, as the single env), and where it
 * restarted, its observed error start / scale in double then float32, as a reset divides it.
 * Returns the number of columns with an action that is not finite. */
KERNEL_INLINE int task_block(const double *restrict P, const double *restrict x,
                             const double *restrict a1, const double *restrict a2,
                             const int *restrict restart,
                             const double *restrict start, const int64_t *restrict steps,
                             int64_t *restrict steps_out, int64_t limit, double *restrict y,
                             float *restrict obs, double *restrict costs,
                             double *restrict reward, double *restrict charge,
                             unsigned char *restrict term, unsigned char *restrict trunc,
                             unsigned char *restrict done, long ld, long m)
{
    const double *T = P + P_SIZE;
    double o[6 * TASK_BLOCK];
    int te[TASK_BLOCK], tr[TASK_BLOCK], near[TASK_BLOCK], bad = 0;
#define TASK_COLUMN(j, STABLE)                                                               \
    task_column(P, x, a1[j], a2[j], restart[j], start[j], steps, steps_out,                 \
                limit, y, costs, reward, ld, j, o, TASK_BLOCK, te, tr, near, j, STABLE)
    _Pragma("GCC ivdep") for (long j = 0; j < m; j++)
        bad += TASK_COLUMN(j, 0);
    for (long j = 0; j < m; j++)  /* rare: redo the columns with close rates */
        if (near[j])
            TASK_COLUMN(j, 1);
#undef TASK_COLUMN
    for (long j = 0; j < m; j++) {
        term[j] = (unsigned char)te[j];
        trunc[j] = (unsigned char)tr[j];
        done[j] = (unsigned char)(te[j] | tr[j]);
        charge[j] = 0.0;
    }
    for (int r = 0; r < 6; r++)
        for (long j = 0; j < m; j++)
            obs[r * ld + j] = (float)o[r * TASK_BLOCK + j];
    for (long j = 0; j < m; j++) {  /* sparse: the columns that ended or restarted */
        if (te[j]) {
            int64_t left = limit - steps_out[j];
            double c = T[T_CHARGE] * (double)(left > 0 ? left : 0);
            charge[j] = c;
            reward[j] = reward[j] - c;
        }
        if (restart[j])
            obs[j] = (float)(start[j] / T[T_RESET]);
    }
    return bad;
}

/* What a task step answers (task_step): an action that is not finite (the outputs are garbage);
 * a restart that found its block of draws spent (nothing computed: refill it and call again);
 * done, with some block now spent (refill those before the next step, so that it need not call
 * twice). */
enum { TASK_BAD_ACTION = 1, TASK_SPENT = 2, TASK_NOW_SPENT = 4 };

/* actions: (n, 2) row-major, float32 or float64; returns TASK_BAD_ACTION if one is not finite,
 * else TASK_NOW_SPENT if a column's block is spent after the step, else 0. The restarts' start
 * errors come from each column's block of draws (row i of the (n, block) `draws`, of which
 * used[i] are spent: the caller has refilled every restarting column's spent block), and
 * used_out = used + restart. */
#define TASK_ARGS                                                                            \
    const double *restrict P, const double *restrict x, const unsigned char *restrict restart, \
        const double *restrict draws, long block, const int64_t *restrict used,              \
        int64_t *restrict used_out, const int64_t *restrict steps,                           \
        int64_t *restrict steps_out, int64_t limit, double *restrict y, float *restrict obs, \
        double *restrict costs, double *restrict reward, double *restrict charge,            \
        unsigned char *restrict term, unsigned char *restrict trunc,                         \
        unsigned char *restrict done, long ld, long n
#if defined(__GNUC__)
#define PREFETCH(p) __builtin_prefetch(p)
#else
#define PREFETCH(p) ((void)(p))
#endif
/* Ask for the start errors that the restarts of columns [lo, hi) will read: each lies in its
 * own column's block, mostly out of cache, and one after the other those loads would each wait
 * for memory. */
#define PREFETCH_STARTS(lo, hi)                                                              \
    for (long i = (lo); i < (hi); i++)                                                       \
        if (restart[i])                                                                      \
            PREFETCH(draws + i * block + used[i]);
/* in blocks of TASK_BLOCK columns (task_block), whose actions (as doubles),
 * restart flags (as ints) and start errors are first copied into the block's own arrays: the
 * loop over a block then holds no type narrower than an int or a float; the next block's start
 * errors are fetched from memory meanwhile */
#define TASK_RANGE(NAME, ATYPE)                                                              \
    CLONES static __attribute__((unused)) int NAME(const ATYPE *restrict a, TASK_ARGS)       \
    {                                                                                        \
        double a1[TASK_BLOCK], a2[TASK_BLOCK], st[TASK_BLOCK];                               \
        int rb[TASK_BLOCK], bad = 0, spent = 0;                                              \
        PREFETCH_STARTS(0, n < TASK_BLOCK ? n : TASK_BLOCK)                                  \
        for (long b = 0; b < n; b += TASK_BLOCK) {                                           \
            long m = n - b < TASK_BLOCK ? n - b : TASK_BLOCK;                                \
            long next = b + 2 * TASK_BLOCK < n ? b + 2 * TASK_BLOCK : n;                     \
            PREFETCH_STARTS(b + m, next)                                                     \
            for (long j = 0; j < m; j++) {                                                   \
                long i = b + j;                                                              \
                int r = restart[i];                                                          \
                a1[j] = (double)a[2 * i];                                                    \
                a2[j] = (double)a[2 * i + 1];                                                \
                rb[j] = r;                                                                   \
                st[j] = r ? draws[i * block + used[i]] : 0.0;                                \
                used_out[i] = used[i] + r;                                                   \
                spent |= used_out[i] >= block;                                               \
            }                                                                                \
            bad += task_block(P, x + b, a1, a2, rb, st, steps + b, steps_out + b, limit,     \
                              y + b, obs + b, costs + b, reward + b, charge + b, term + b,   \
                              trunc + b, done + b, ld, m);                                   \
        }                                                                                    \
        return bad ? TASK_BAD_ACTION : spent ? TASK_NOW_SPENT : 0;                          \
    }
TASK_RANGE(task_range_f32, float)
TASK_RANGE(task_range_f64, double)

#endif

/* The exact zero-order-hold step of eq. (14) and the regulation task on it, one sub-env per
 * column: the loops of the compiled kernel (_kernel.c), the env's step and the reference loop
 * that `mt-gym bench-env` times alike.
 *
 * Every constant comes from mt_gym.plant.zoh.ExactStep (packed by mt_gym/plant/compiled.py);
 * nothing of the physics is derived here. The formulas and their order of operations are those
 * of ExactStep.advance_columns, so the two agree to round-off (the tests check 1e-12 relative
 * over 1000 steps).
 *
 * Bit-for-bit rules: the loops use only IEEE +, -, *, / and comparisons (no contraction into
 * FMA: built with -ffp-contract=off) and the exponential below, which is plain arithmetic, so
 * the vectorised body and the scalar remainder of a loop compute the same bits, whichever
 * instruction set the loop was compiled for. A column gives the same result alone (n = 1, the
 * single env) as inside a batch (the vector env).
 */
#ifndef MT_GYM_KERNEL_CORE_H
#define MT_GYM_KERNEL_CORE_H

#include <stdint.h>
#include <string.h>

/* Forced: each loop must see its whole body to vectorise it. */
#define KERNEL_INLINE static inline __attribute__((always_inline))

/* Layout of the packed constants of one plant (ExactStep), doubles. */
enum {
    P_H = 0,        /* hold period h [s] */
    P_LAM = 1,      /* eigenvalues λ_i, 4 */
    P_EXPLAM = 5,   /* e^{λ_i h}, 4 */
    P_C1 = 9,       /* activation rates c1, c2, c3 per muscle, 2 each */
    P_C2 = 11,
    P_C3 = 13,
    P_MAP = 15,     /* the affine map [A_d | C_φ | W], 4 x 14 row-major */
    P_SIZE = 71,
};

/* Layout of the constants of one column of StackedExactStep (mt_gym/plant/stacked.py), doubles:
 * each column's own in one contiguous row, so that a reset writes a few cache lines a plant and
 * the loop reads them in one sequential stream. */
enum {
    S_LAM = 0,      /* λ_i, 4 */
    S_EXPLAM = 4,   /* e^{λ_i h}, 4 */
    S_C1 = 8,       /* c1, c2, c3 per muscle, 2 each */
    S_C2 = 10,
    S_C3 = 12,
    S_MAP = 14,     /* the affine map, 4 x 14 row-major */
    S_SIZE = 70,
};

/* Layout of the task constants that follow the plant's (mt_gym/envs/fused.py). */
enum {
    T_SCALE = 0,    /* reciprocals of the observation scales of x̃1, x2, F1, F2 */
    T_REGION = 4,   /* error_low, error_high, max_speed, max_force1, max_force2 */
    T_WEIGHT = 9,   /* w_e / e_s^2, w_v / v_s^2, w_u */
    T_HIGH = 12,    /* upper observation bounds, 6 (lower: -high, activations 0) */
    T_CHARGE = 18,  /* w_e: the termination charge per step left (EnvConfig.termination_cost) */
    T_RESET = 19,   /* the error's observation scale, which a reset observation divides by */
    T_SIZE = 20,
};

#ifndef KERNEL_EXP
/* e^x for x in [-708, 708] (clamped there: beyond, e^x is below 3.4e-308 or overflows), to
 * about 1 ulp: x = k ln2 + r with |r| <= ln2/2 (Cody and Waite's two-part ln2, exact
 * products), e^r by its Taylor series to r^13 (truncation below 5e-18 relative), times 2^k
 * built in the exponent bits. Arithmetic only, so it vectorises with no maths library. */
KERNEL_INLINE double kernel_exp(double x)
{
    const double shifter = 0x1.8p52;
    x = x < -708.0 ? -708.0 : x;
    x = x > 708.0 ? 708.0 : x;
    double t = x * 0x1.71547652b82fep0 + shifter;   /* round(x / ln2) in the low bits */
    double k = t - shifter;
    double r = (x - k * 0x1.62e42fee00000p-1) - k * 0x1.a39ef35793c76p-33;
    double p = 1.0 / 6227020800.0;                   /* 1/13! */
    p = p * r + 1.0 / 479001600.0;
    p = p * r + 1.0 / 39916800.0;
    p = p * r + 1.0 / 3628800.0;
    p = p * r + 1.0 / 362880.0;
    p = p * r + 1.0 / 40320.0;
    p = p * r + 1.0 / 5040.0;
    p = p * r + 1.0 / 720.0;
    p = p * r + 1.0 / 120.0;
    p = p * r + 1.0 / 24.0;
    p = p * r + 1.0 / 6.0;
    p = p * r + 0.5;
    p = p * r + 1.0;
    p = p * r + 1.0;
    int64_t bits;
    memcpy(&bits, &t, sizeof bits);
    bits = (bits - 0x4338000000000000LL + 1023) << 52;   /* k + 1023 in the exponent field */
    double scale;
    memcpy(&scale, &bits, sizeof scale);
    return p * scale;
}
#define KERNEL_EXP kernel_exp
#endif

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
    double ps = -1.0 / 25852016738884976640000.0;   /* -1/23! */
    double pc = -1.0 / 1124000727777607680000.0;    /* -1/22! */
    ps = ps * r2 + 1.0 / 51090942171709440000.0;    /* 1/21!, 1/20! */
    pc = pc * r2 + 1.0 / 2432902008176640000.0;
    ps = ps * r2 + -1.0 / 121645100408832000.0;
    pc = pc * r2 + -1.0 / 6402373705728000.0;
    ps = ps * r2 + 1.0 / 355687428096000.0;
    pc = pc * r2 + 1.0 / 20922789888000.0;
    ps = ps * r2 + -1.0 / 1307674368000.0;
    pc = pc * r2 + -1.0 / 87178291200.0;
    ps = ps * r2 + 1.0 / 6227020800.0;
    pc = pc * r2 + 1.0 / 479001600.0;
    ps = ps * r2 + -1.0 / 39916800.0;
    pc = pc * r2 + -1.0 / 3628800.0;
    ps = ps * r2 + 1.0 / 362880.0;
    pc = pc * r2 + 1.0 / 40320.0;
    ps = ps * r2 + -1.0 / 5040.0;
    pc = pc * r2 + -1.0 / 720.0;
    ps = ps * r2 + 1.0 / 120.0;
    pc = pc * r2 + 1.0 / 24.0;
    ps = ps * r2 + -1.0 / 6.0;
    pc = pc * r2 + -1.0 / 2.0;
    double s = r + r * (r2 * ps), c = 1.0 + r2 * pc;
    switch ((int)((int64_t)k & 3)) {
    case 0: *sin_x = s, *cos_x = c; break;
    case 1: *sin_x = c, *cos_x = -s; break;
    case 2: *sin_x = -s, *cos_x = -c; break;
    default: *sin_x = -c, *cos_x = s; break;
    }
}

/* g_j ψ_ji, with ψ_ji = ∫_0^h e^{λ_i (h - s)} e^{-μ_j s} ds = (e^{λ h} - e^{-μ h}) / (λ + μ),
 * given both exponentials: the quotient as ExactStep.advance_columns evaluates it. Where
 * |λ + μ| h < 0.1 the quotient cancels (up to 1e-15 relative error at the threshold; ExactStep
 * switches at 1e-3); there *near counts it, and with `stable` its equal
 * h e^{max(λ, -μ) h} exprel(-|λ + μ| h) of zoh.py is used instead, exprel(z) = (e^z - 1) / z by
 * its Taylor series to z^10 (truncation below 3e-18 there), and true divisions elsewhere. */
KERNEL_INLINE double gap_psi(double h, double lam, double elam, double mu, double emu, double g,
                             double inv_d, const int stable, int *near)
{
    double d = lam + mu;
    /* inv_d = 1 / d from one shared division (plant_column) where no rates are close */
    double quotient = stable ? (elam - emu) * g / d : (elam - emu) * g * inv_d;
    double z = (d < 0.0 ? d : -d) * h;
    int close = z > -0.1;
    *near += close ? 1 : 0;  /* a sum: AVX-512 gcc reduces ints, not its mask bits */
    if (!stable)
        return quotient;
    double p = 1.0 / 39916800.0;                    /* 1/11! */
    p = p * z + 1.0 / 3628800.0;
    p = p * z + 1.0 / 362880.0;
    p = p * z + 1.0 / 40320.0;
    p = p * z + 1.0 / 5040.0;
    p = p * z + 1.0 / 720.0;
    p = p * z + 1.0 / 120.0;
    p = p * z + 1.0 / 24.0;
    p = p * z + 1.0 / 6.0;
    p = p * z + 0.5;
    p = p * z + 1.0;
    double series = g * (h * (lam > -mu ? elam : emu) * p);
    return close ? series : quotient;
}

#define DOT14(A, s)                                                                         \
    (A[0 * (s)] * z0 + A[1 * (s)] * z1 + A[2 * (s)] * z2 + A[3 * (s)] * z3 + A[4 * (s)] * z4 \
     + A[5 * (s)] * z5 + A[6 * (s)] * z6 + A[7 * (s)] * z7 + A[8 * (s)] * z8                 \
     + A[9 * (s)] * z9 + A[10 * (s)] * z10 + A[11 * (s)] * z11 + A[12 * (s)] * z12           \
     + A[13 * (s)] * z13)

/* One column of ExactStep.advance_columns (stacked = 0: constants in P) or of
 * StackedExactStep.advance_columns (stacked = 1: this column's constant S_k at C[S_k * cs];
 * P holds h only): x (6, ld) -> y (6, ld) at column i, under u1, u2 in [0, 1]. `stacked` and
 * `stable` are constants at every call, so each loop is compiled without a branch (a branch
 * would stop it vectorising); see gap_psi for `stable`. */
KERNEL_INLINE void plant_column(const double *restrict P, const double *restrict C, long cs,
                                const double *restrict x, double *restrict y, long ld, long i,
                                double u1, double u2, const int stacked, const int stable,
                                int *near)
{
    const double h = P[P_H];
    double l[4], el[4], c1[2], c2[2], c3[2];
    const double *M;
    long s = 1;
    if (stacked) {
        for (int k = 0; k < 4; k++) {
            l[k] = C[(S_LAM + k) * cs];
            el[k] = C[(S_EXPLAM + k) * cs];
        }
        for (int j = 0; j < 2; j++) {
            c1[j] = C[(S_C1 + j) * cs];
            c2[j] = C[(S_C2 + j) * cs];
            c3[j] = C[(S_C3 + j) * cs];
        }
        M = C + S_MAP * cs;
        s = cs;
    } else {
        for (int k = 0; k < 4; k++) {
            l[k] = P[P_LAM + k];
            el[k] = P[P_EXPLAM + k];
        }
        for (int j = 0; j < 2; j++) {
            c1[j] = P[P_C1 + j];
            c2[j] = P[P_C2 + j];
            c3[j] = P[P_C3 + j];
        }
        M = P + P_MAP;
    }
    double mu1 = u1 * c2[0] + c1[0];
    double mu2 = u2 * c2[1] + c1[1];
    double inv1[5], inv2[5];  /* 1 / (λ_k + μ_j), k < 4, and 1 / μ_j */
    if (!stable) {  /* ten quotients from two divisions: divisions are the loop's slowest step */
        double d[4], p01, p23, q;
        for (int k = 0; k < 4; k++)
            d[k] = l[k] + mu1;
        p01 = d[0] * d[1], p23 = d[2] * d[3], q = 1.0 / (p01 * p23 * mu1);
        inv1[4] = p01 * p23 * q, q *= mu1;
        inv1[0] = d[1] * p23 * q, inv1[1] = d[0] * p23 * q;
        inv1[2] = p01 * d[3] * q, inv1[3] = p01 * d[2] * q;
        for (int k = 0; k < 4; k++)
            d[k] = l[k] + mu2;
        p01 = d[0] * d[1], p23 = d[2] * d[3], q = 1.0 / (p01 * p23 * mu2);
        inv2[4] = p01 * p23 * q, q *= mu2;
        inv2[0] = d[1] * p23 * q, inv2[1] = d[0] * p23 * q;
        inv2[2] = p01 * d[3] * q, inv2[3] = p01 * d[2] * q;
    } else {
        for (int k = 0; k < 5; k++)
            inv1[k] = inv2[k] = 0.0;  /* unused: true divisions */
    }
    double ai1 = stable ? (u1 * c3[0]) / mu1 : (u1 * c3[0]) * inv1[4];
    double ai2 = stable ? (u2 * c3[1]) / mu2 : (u2 * c3[1]) * inv2[4];
    double e1 = KERNEL_EXP(mu1 * -h);
    double e2 = KERNEL_EXP(mu2 * -h);
    double g1 = x[4 * ld + i] - ai1;
    double g2 = x[5 * ld + i] - ai2;
    double z0 = x[i], z1 = x[ld + i], z2 = x[2 * ld + i], z3 = x[3 * ld + i];
    double z4 = ai1, z5 = ai2;
    double z6, z7, z8, z9, z10, z11, z12, z13;
    z6 = gap_psi(h, l[0], el[0], mu1, e1, g1, inv1[0], stable, near);
    z7 = gap_psi(h, l[1], el[1], mu1, e1, g1, inv1[1], stable, near);
    z8 = gap_psi(h, l[2], el[2], mu1, e1, g1, inv1[2], stable, near);
    z9 = gap_psi(h, l[3], el[3], mu1, e1, g1, inv1[3], stable, near);
    z10 = gap_psi(h, l[0], el[0], mu2, e2, g2, inv2[0], stable, near);
    z11 = gap_psi(h, l[1], el[1], mu2, e2, g2, inv2[1], stable, near);
    z12 = gap_psi(h, l[2], el[2], mu2, e2, g2, inv2[2], stable, near);
    z13 = gap_psi(h, l[3], el[3], mu2, e2, g2, inv2[3], stable, near);
    y[i] = DOT14((M), s);
    y[ld + i] = DOT14((M + 14 * s), s);
    y[2 * ld + i] = DOT14((M + 28 * s), s);
    y[3 * ld + i] = DOT14((M + 42 * s), s);
    y[4 * ld + i] = ai1 + g1 * e1;
    y[5 * ld + i] = ai2 + g2 * e2;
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

#endif

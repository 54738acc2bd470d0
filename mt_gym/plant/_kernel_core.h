/* The exact zero-order-hold step of eq. (14), one plant per column: the loops of the plant's
 * compiled kernel (_kernel.c) and of the task's (mt_gym/envs/_kernel/task_core.h), which
 * includes this file. Nothing here knows of rewards, episodes or observations.
 *
 * Every constant comes from mt_gym.plant.zoh.ExactStep (packed by mt_gym/plant/compiled.py);
 * nothing of the physics is derived here. The formulas and their order of operations are those
 * of mt_gym.plant.zoh.advance_columns, so the numpy step gives the same bits.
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

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && !defined(MT_GYM_NO_CLONES)
/* the x86-64 micro-architecture levels: AVX-512 (F, BW, DQ, VL), AVX2, SSE2; picked when the
 * module loads, so the built file runs on any x86-64 */
#define CLONES __attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
#else
#define CLONES
#endif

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

#ifndef KERNEL_EXP
/* 1/13!, 1/12!, ..., 1/2!, 1, 1: e^r's Taylor coefficients, highest first, for Horner's rule */
static const double EXP_SERIES[14] = {
    1.0 / 6227020800.0, 1.0 / 479001600.0, 1.0 / 39916800.0, 1.0 / 3628800.0, 1.0 / 362880.0,
    1.0 / 40320.0, 1.0 / 5040.0, 1.0 / 720.0, 1.0 / 120.0, 1.0 / 24.0, 1.0 / 6.0, 0.5, 1.0, 1.0,
};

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
    double p = EXP_SERIES[0];
    for (int i = 1; i < 14; i++)
        p = p * r + EXP_SERIES[i];
    int64_t bits;
    memcpy(&bits, &t, sizeof bits);
    bits = (bits - 0x4338000000000000LL + 1023) << 52;   /* k + 1023 in the exponent field */
    double scale;
    memcpy(&scale, &bits, sizeof scale);
    return p * scale;
}
#define KERNEL_EXP kernel_exp
#endif

/* inv[k] = 1 / (λ_k + μ), k < 4, and inv[4] = 1 / μ, from one division: the products of the
 * other four factors times the inverse of all five */
KERNEL_INLINE void rate_inverses(const double *lam, double mu, double *inv)
{
    double d[4];
    for (int k = 0; k < 4; k++)
        d[k] = lam[k] + mu;
    double p01 = d[0] * d[1], p23 = d[2] * d[3], q = 1.0 / (p01 * p23 * mu);
    inv[4] = p01 * p23 * q, q *= mu;
    inv[0] = d[1] * p23 * q, inv[1] = d[0] * p23 * q;
    inv[2] = p01 * d[3] * q, inv[3] = p01 * d[2] * q;
}

/* 1/11!, 1/10!, ..., 1/2!, 1: the Taylor coefficients of exprel (mt_gym.plant.zoh.EXPREL_SERIES) */
static const double EXPREL_SERIES[11] = {
    1.0 / 39916800.0, 1.0 / 3628800.0, 1.0 / 362880.0, 1.0 / 40320.0, 1.0 / 5040.0,
    1.0 / 720.0, 1.0 / 120.0, 1.0 / 24.0, 1.0 / 6.0, 0.5, 1.0,
};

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
    double p = EXPREL_SERIES[0];
    for (int i = 1; i < 11; i++)
        p = p * z + EXPREL_SERIES[i];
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
        rate_inverses(l, mu1, inv1);
        rate_inverses(l, mu2, inv2);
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

#endif

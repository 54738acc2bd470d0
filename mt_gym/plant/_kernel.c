/* mt_gym.plant._kernel: the compiled exact step (see _kernel_core.h), for mt_gym/plant/compiled.py.
 *
 * One function, plant_step: the plant only. The task on top of it (reward, termination,
 * autoreset, observation) is the envs' module, mt_gym/envs/_kernel/task.c. The loops run on the
 * calling thread: on two shared cores a second thread lost more to waiting than it gained
 * (measured with mt-gym's vector env at 4096 to 65536 sub-envs).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include "_kernel_args.h"
#include "_kernel_core.h"

/* ---- loops over the columns [0, n) of arrays whose rows are ld apart ----
 * Each runs the quotient form of ψ first, then again with the series the columns that have
 * nearly equal rates (gap_psi), so each column's bits are the same in any batch. */

/* one plant (P) */
CLONES static void plant_range(const double *restrict P, const double *restrict x,
                               const double *restrict u, double *restrict y, long ld, long n)
{
    int near = 0;
    _Pragma("GCC ivdep") for (long i = 0; i < n; i++)
        plant_column(P, NULL, 0, x, y, ld, i, u[i], u[ld + i], 0, 0, &near);
    for (long i = 0; near && i < n; i++) { /* rare: redo the columns with close rates */
        int close = 0;
        plant_column(P, NULL, 0, x, y, ld, i, u[i], u[ld + i], 0, 0, &close);
        if (close)
            plant_column(P, NULL, 0, x, y, ld, i, u[i], u[ld + i], 0, 1, &close);
    }
}

/* per-column plants (P: h only; C: one row of S_SIZE constants per column), in blocks of 8
 * columns whose constants are first copied into one row per constant (T), so that the loop
 * over a block reads them as vectors */
enum { BLOCK = 8 };
CLONES static void stacked_range(const double *restrict P, const double *restrict C,
                                 const double *restrict x, const double *restrict u,
                                 double *restrict y, long ld, long n)
{
    int near = 0;
    double T[S_SIZE * BLOCK];
    for (long b = 0; b < n; b += BLOCK) {
        long m = n - b < BLOCK ? n - b : BLOCK;
        for (long l = 0; l < m; l++)
            for (int k = 0; k < S_SIZE; k++)
                T[k * BLOCK + l] = C[(b + l) * S_SIZE + k];
        _Pragma("GCC ivdep") for (long l = 0; l < m; l++)
            plant_column(P, T + l, BLOCK, x, y, ld, b + l, u[b + l], u[ld + b + l], 1, 0, &near);
    }
    for (long i = 0; near && i < n; i++) { /* rare: redo the columns with close rates */
        int close = 0;
        plant_column(P, C + S_SIZE * i, 1, x, y, ld, i, u[i], u[ld + i], 1, 0, &close);
        if (close)
            plant_column(P, C + S_SIZE * i, 1, x, y, ld, i, u[i], u[ld + i], 1, 1, &close);
    }
}

/* plant_step(P, constants, x, u, out, n): ExactStep.advance_columns (P: the packed plant;
 * constants None) or StackedExactStep.advance_columns (P: [h]; constants: the (n, S_SIZE) rows
 * of StackedExactStep.kernel_constants) into out. */
static PyObject *py_plant_step(PyObject *self, PyObject *args)
{
    PyObject *po, *co, *xo, *uo, *yo;
    Py_ssize_t n;
    if (!PyArg_ParseTuple(args, "OOOOOn", &po, &co, &xo, &uo, &yo, &n))
        return NULL;
    int stacked = co != Py_None;
    Buffers b = {.count = 0};
    const double *P = get(&b, po, stacked ? 1 : P_SIZE, 8, 0, "plant"), *C = NULL;
    if (stacked)
        C = P ? get(&b, co, S_SIZE * n, 8, 0, "constants") : NULL;
    int ok = stacked ? C != NULL : P != NULL;
    const double *x = ok ? get(&b, xo, 6 * n, 8, 0, "x") : NULL;
    const double *u = x ? get(&b, uo, 2 * n, 8, 0, "u") : NULL;
    double *y = u ? get(&b, yo, 6 * n, 8, 1, "out") : NULL;
    if (!y) {
        release(&b);
        return NULL;
    }
    Py_BEGIN_ALLOW_THREADS
    if (stacked)
        stacked_range(P, C, x, u, y, n, n);
    else
        plant_range(P, x, u, y, n, n);
    Py_END_ALLOW_THREADS
    release(&b);
    Py_RETURN_NONE;
}

static PyMethodDef methods[] = {
    {"plant_step", py_plant_step, METH_VARARGS,
     "plant_step(plant, constants, x, u, out, n): "
     "ExactStep.advance_columns (constants None) or "
     "StackedExactStep.advance_columns (plant [h], constants (n, 70)) into out."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_kernel", NULL, -1, methods};

PyMODINIT_FUNC PyInit__kernel(void) { return PyModule_Create(&module); }

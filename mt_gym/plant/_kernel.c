/* mt_gym.plant._kernel: the compiled exact step (see _kernel_core.h), for mt_gym/plant/compiled.py.
 *
 * Python passes every array through the buffer protocol (no numpy headers needed to build);
 * compiled.py checks shapes, dtypes and contiguity before calling, and this file checks only
 * the sizes it reads or writes. The loops are compiled for several instruction sets
 * (target_clones, chosen when the module loads, so the built file runs on any x86-64) and split
 * over OpenMP threads when asked; without OpenMP they run on one thread.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include "_kernel_core.h"

#ifdef _OPENMP
#include <omp.h>
#endif

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && !defined(MT_GYM_NO_CLONES)
/* the x86-64 micro-architecture levels: AVX-512 (F, BW, DQ, VL), AVX2, SSE2 */
#define CLONES __attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
#else
#define CLONES
#endif

/* ---- loops over a range of columns [0, n) of arrays whose rows are ld apart ----
 * Each runs the quotient form of ψ first; only if some column has nearly equal rates does it
 * run again with the series there (gap_psi), so each column's bits are the same in any batch. */

#define PLANT_RANGE(NAME, STACKED)                                                           \
    CLONES static void NAME(const double *restrict P, const double *restrict lam,            \
                            const double *restrict elam, const double *restrict rates,       \
                            const double *restrict map, const double *restrict x,            \
                            const double *restrict u, double *restrict y, long ld, long n)   \
    {                                                                                        \
        int near = 0;                                                                        \
        _Pragma("GCC ivdep") for (long i = 0; i < n; i++)                                    \
            plant_column(P, lam, elam, rates, map, x, y, ld, i, u[i], u[ld + i], STACKED, 0, \
                         &near);                                                             \
        for (long i = 0; near && i < n; i++) { /* rare: redo the columns with close rates */ \
            int close = 0;                                                                   \
            plant_column(P, lam, elam, rates, map, x, y, ld, i, u[i], u[ld + i], STACKED, 0, \
                         &close);                                                            \
            if (close)                                                                       \
                plant_column(P, lam, elam, rates, map, x, y, ld, i, u[i], u[ld + i],         \
                             STACKED, 1, &close);                                            \
        }                                                                                    \
    }
/* one plant (P), and per-column plants (P: h only) */
PLANT_RANGE(plant_range, 0)
PLANT_RANGE(stacked_range, 1)

/* actions: (n, 2) row-major, float32 or float64; returns 1 if one is not finite */
#define TASK_ARGS                                                                            \
    const double *restrict P, const double *restrict x, const unsigned char *restrict restart, \
        const double *restrict start, const int64_t *restrict steps,                         \
        int64_t *restrict steps_out, int64_t limit, double *restrict y, float *restrict obs, \
        double *restrict costs, double *restrict reward, unsigned char *restrict term,       \
        unsigned char *restrict trunc, long ld, long n
#define TASK_COLUMN(i, STABLE, NEAR)                                                         \
    task_column(P, x, (double)a[2 * (i)], (double)a[2 * (i) + 1], restart[i], start[i], steps, \
                steps_out, limit, y, obs, costs, reward, term, trunc, ld, i, STABLE, NEAR)
#define TASK_RANGE(NAME, ATYPE)                                                              \
    CLONES static int NAME(const ATYPE *restrict a, TASK_ARGS)                               \
    {                                                                                        \
        int bad = 0, near = 0;                                                               \
        _Pragma("GCC ivdep") for (long i = 0; i < n; i++) bad += TASK_COLUMN(i, 0, &near);   \
        for (long i = 0; near && i < n; i++) { /* rare: redo the columns with close rates */ \
            int close = 0;                                                                   \
            TASK_COLUMN(i, 0, &close);                                                       \
            if (close)                                                                       \
                TASK_COLUMN(i, 1, &close);                                                   \
        }                                                                                    \
        return bad;                                                                          \
    }
TASK_RANGE(task_range_f32, float)
TASK_RANGE(task_range_f64, double)

/* ---- threads: contiguous chunks, a multiple of 8 columns each ---- */

static long chunk_bounds(long n, int threads, int t, long *lo)
{
    long size = (n + threads - 1) / threads;
    size = (size + 7) / 8 * 8;
    long start = (long)t * size;
    long stop = start + size < n ? start + size : n;
    *lo = start < n ? start : n;
    return stop - *lo;
}

static int clamp_threads(int threads, long n)
{
#ifdef _OPENMP
    if (threads < 1)
        threads = 1;
    long most = (n + 1023) / 1024;  /* below ~1000 columns a thread costs more than it saves */
    return threads > most ? (int)most : threads;
#else
    (void)n;
    (void)threads;
    return 1;
#endif
}

/* ---- argument helpers ---- */

typedef struct {
    Py_buffer views[16];
    int count;
} Buffers;

static void release(Buffers *b)
{
    for (int k = 0; k < b->count; k++)
        PyBuffer_Release(&b->views[k]);
    b->count = 0;
}

/* Get a C-contiguous buffer of at least `items` items of `itemsize` bytes. */
static void *get(Buffers *b, PyObject *obj, Py_ssize_t items, Py_ssize_t itemsize, int writable,
                 const char *name)
{
    Py_buffer *v = &b->views[b->count];
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, v, flags) < 0)
        return NULL;
    b->count++;
    if (itemsize == 0)  /* any item size: the caller checks it */
        itemsize = v->itemsize;
    if (v->itemsize != itemsize || v->len < items * itemsize) {
        PyErr_Format(PyExc_ValueError, "%s: expected %zd items of %zd bytes", name, items,
                     itemsize);
        return NULL;
    }
    return v->buf;
}

/* ---- Python functions ---- */

static PyObject *py_plant_step(PyObject *self, PyObject *args)
{
    PyObject *po, *xo, *uo, *yo;
    Py_ssize_t n;
    int threads;
    if (!PyArg_ParseTuple(args, "OOOOni", &po, &xo, &uo, &yo, &n, &threads))
        return NULL;
    Buffers b = {.count = 0};
    const double *P = get(&b, po, P_SIZE, 8, 0, "plant");
    const double *x = P ? get(&b, xo, 6 * n, 8, 0, "x") : NULL;
    const double *u = x ? get(&b, uo, 2 * n, 8, 0, "u") : NULL;
    double *y = u ? get(&b, yo, 6 * n, 8, 1, "out") : NULL;
    if (!y) {
        release(&b);
        return NULL;
    }
    threads = clamp_threads(threads, n);
    Py_BEGIN_ALLOW_THREADS
    if (threads == 1) {
        plant_range(P, NULL, NULL, NULL, NULL, x, u, y, n, n);
    } else {
#ifdef _OPENMP
#pragma omp parallel num_threads(threads)
        {
            long lo, m = chunk_bounds(n, threads, omp_get_thread_num(), &lo);
            if (m > 0)
                plant_range(P, NULL, NULL, NULL, NULL, x + lo, u + lo, y + lo, n, m);
        }
#endif
    }
    Py_END_ALLOW_THREADS
    release(&b);
    Py_RETURN_NONE;
}

static PyObject *py_stacked_step(PyObject *self, PyObject *args)
{
    double h;
    PyObject *lo_, *eo, *ro, *mo, *xo, *uo, *yo;
    Py_ssize_t n;
    int threads;
    if (!PyArg_ParseTuple(args, "dOOOOOOOni", &h, &lo_, &eo, &ro, &mo, &xo, &uo, &yo, &n,
                          &threads))
        return NULL;
    Buffers b = {.count = 0};
    const double *lam = get(&b, lo_, 4 * n, 8, 0, "lam");
    const double *elam = lam ? get(&b, eo, 4 * n, 8, 0, "exp_lam") : NULL;
    const double *rates = elam ? get(&b, ro, 6 * n, 8, 0, "rates") : NULL;
    const double *map = rates ? get(&b, mo, 56 * n, 8, 0, "map") : NULL;
    const double *x = map ? get(&b, xo, 6 * n, 8, 0, "x") : NULL;
    const double *u = x ? get(&b, uo, 2 * n, 8, 0, "u") : NULL;
    double *y = u ? get(&b, yo, 6 * n, 8, 1, "out") : NULL;
    if (!y) {
        release(&b);
        return NULL;
    }
    threads = clamp_threads(threads, n);
    Py_BEGIN_ALLOW_THREADS
    if (threads == 1) {
        stacked_range(&h, lam, elam, rates, map, x, u, y, n, n);
    } else {
#ifdef _OPENMP
#pragma omp parallel num_threads(threads)
        {
            long lo, m = chunk_bounds(n, threads, omp_get_thread_num(), &lo);
            if (m > 0)
                stacked_range(&h, lam + lo, elam + lo, rates + lo, map + lo, x + lo, u + lo,
                            y + lo, n, m);
        }
#endif
    }
    Py_END_ALLOW_THREADS
    release(&b);
    Py_RETURN_NONE;
}

/* task_step(constants, x, actions, restart, start, steps, steps_out, limit, out, obs, costs,
 *           reward, terminated, truncated, n, threads) -> True if every action is finite (else the
 * outputs, steps included, are garbage and must be dropped). */
static PyObject *py_task_step(PyObject *self, PyObject *args)
{
    PyObject *po, *xo, *ao, *ro, *so, *ko, *ko2, *yo, *oo, *co, *wo, *to, *tro;
    Py_ssize_t n, limit;
    int threads;
    if (!PyArg_ParseTuple(args, "OOOOOOOnOOOOOOni", &po, &xo, &ao, &ro, &so, &ko, &ko2, &limit,
                          &yo, &oo, &co, &wo, &to, &tro, &n, &threads))
        return NULL;
    Buffers b = {.count = 0};
    const double *P = get(&b, po, P_SIZE + T_SIZE, 8, 0, "constants");
    const double *x = P ? get(&b, xo, 6 * n, 8, 0, "x") : NULL;
    Py_buffer *av = &b.views[b.count];
    const void *a = x ? get(&b, ao, 2 * n, 0, 0, "actions") : NULL;
    if (a && !(av->itemsize == 4 && av->format && av->format[0] == 'f')
        && !(av->itemsize == 8 && av->format && av->format[0] == 'd')) {
        PyErr_SetString(PyExc_ValueError, "actions: expected float32 or float64");
        a = NULL;
    }
    const unsigned char *restart = a ? get(&b, ro, n, 1, 0, "restart") : NULL;
    const double *start = restart ? get(&b, so, n, 8, 0, "start") : NULL;
    const int64_t *steps = start ? get(&b, ko, n, 8, 0, "steps") : NULL;
    int64_t *steps_out = steps ? get(&b, ko2, n, 8, 1, "steps_out") : NULL;
    double *y = steps_out ? get(&b, yo, 6 * n, 8, 1, "out") : NULL;
    float *obs = y ? get(&b, oo, 6 * n, 4, 1, "obs") : NULL;
    double *costs = obs ? get(&b, co, 3 * n, 8, 1, "costs") : NULL;
    double *reward = costs ? get(&b, wo, n, 8, 1, "reward") : NULL;
    unsigned char *term = reward ? get(&b, to, n, 1, 1, "terminated") : NULL;
    unsigned char *trunc = term ? get(&b, tro, n, 1, 1, "truncated") : NULL;
    if (!trunc) {
        release(&b);
        return NULL;
    }
    int f32 = av->itemsize == 4;
    int bad = 0;
    threads = clamp_threads(threads, n);
    Py_BEGIN_ALLOW_THREADS
    if (threads == 1) {
        bad = f32 ? task_range_f32(a, P, x, restart, start, steps, steps_out, limit, y, obs,
                                   costs, reward, term, trunc, n, n)
                  : task_range_f64(a, P, x, restart, start, steps, steps_out, limit, y, obs,
                                   costs, reward, term, trunc, n, n);
    } else {
#ifdef _OPENMP
#pragma omp parallel num_threads(threads) reduction(| : bad)
        {
            long lo, m = chunk_bounds(n, threads, omp_get_thread_num(), &lo);
            if (m > 0) {
                if (f32)
                    bad |= task_range_f32((const float *)a + 2 * lo, P, x + lo, restart + lo,
                                          start + lo, steps + lo, steps_out + lo, limit, y + lo,
                                          obs + lo,
                                          costs + lo, reward + lo, term + lo, trunc + lo, n, m);
                else
                    bad |= task_range_f64((const double *)a + 2 * lo, P, x + lo, restart + lo,
                                          start + lo, steps + lo, steps_out + lo, limit, y + lo,
                                          obs + lo,
                                          costs + lo, reward + lo, term + lo, trunc + lo, n, m);
            }
        }
#endif
    }
    Py_END_ALLOW_THREADS
    release(&b);
    if (!bad)
        Py_RETURN_TRUE;
    Py_RETURN_FALSE;
}

/* task_one(constants, x, action, out, obs) -> (cost_error, cost_velocity, cost_effort,
 * terminated), or None if the action is not finite: task_step for one column and no autoreset,
 * through the same loop (the single env's step, without allocating numpy arrays). */
static PyObject *py_task_one(PyObject *self, PyObject *args)
{
    PyObject *po, *xo, *ao, *yo, *oo;
    if (!PyArg_ParseTuple(args, "OOOOO", &po, &xo, &ao, &yo, &oo))
        return NULL;
    Buffers b = {.count = 0};
    const double *P = get(&b, po, P_SIZE + T_SIZE, 8, 0, "constants");
    const double *x = P ? get(&b, xo, 6, 8, 0, "x") : NULL;
    Py_buffer *av = &b.views[b.count];
    const void *a = x ? get(&b, ao, 2, 0, 0, "action") : NULL;
    if (a && !(av->itemsize == 4 && av->format && av->format[0] == 'f')
        && !(av->itemsize == 8 && av->format && av->format[0] == 'd')) {
        PyErr_SetString(PyExc_ValueError, "action: expected float32 or float64");
        a = NULL;
    }
    double *y = a ? get(&b, yo, 6, 8, 1, "out") : NULL;
    float *obs = y ? get(&b, oo, 6, 4, 1, "obs") : NULL;
    if (!obs) {
        release(&b);
        return NULL;
    }
    unsigned char restart = 0, term, trunc;
    double start = 0.0, costs[3], reward;
    int64_t steps = 0, steps_out;
    int bad = av->itemsize == 4
                  ? task_range_f32(a, P, x, &restart, &start, &steps, &steps_out, INT64_MAX, y,
                                   obs, costs, &reward, &term, &trunc, 1, 1)
                  : task_range_f64(a, P, x, &restart, &start, &steps, &steps_out, INT64_MAX, y,
                                   obs, costs, &reward, &term, &trunc, 1, 1);
    release(&b);
    if (bad)
        Py_RETURN_NONE;
    return Py_BuildValue("(dddO)", costs[0], costs[1], costs[2], term ? Py_True : Py_False);
}

/* reference_loop(constants, x, y, actions, restart, start, steps, limit, obs, costs, reward,
 *                terminated, truncated, n, count, threads): `count` steps of the plain task in
 * one C loop, no Python between them (the machine's limit that bench-env compares the env
 * with): actions (16, n, 2) float32 used in turn, x and y (6, n) swapped every step, restart
 * = terminated | truncated of the step before, from the errors `start`. */
static PyObject *py_reference_loop(PyObject *self, PyObject *args)
{
    PyObject *po, *xo, *yo, *ao, *ro, *so, *ko, *oo, *co, *wo, *to, *tro;
    Py_ssize_t n, limit, count;
    int threads;
    if (!PyArg_ParseTuple(args, "OOOOOOOnOOOOOnni", &po, &xo, &yo, &ao, &ro, &so, &ko, &limit,
                          &oo, &co, &wo, &to, &tro, &n, &count, &threads))
        return NULL;
    Buffers b = {.count = 0};
    const double *P = get(&b, po, P_SIZE + T_SIZE, 8, 0, "constants");
    double *x = P ? get(&b, xo, 6 * n, 8, 1, "x") : NULL;
    double *y = x ? get(&b, yo, 6 * n, 8, 1, "y") : NULL;
    const float *a = y ? get(&b, ao, 32 * n, 4, 0, "actions") : NULL;
    unsigned char *restart = a ? get(&b, ro, n, 1, 1, "restart") : NULL;
    const double *start = restart ? get(&b, so, n, 8, 0, "start") : NULL;
    int64_t *steps = start ? get(&b, ko, n, 8, 1, "steps") : NULL;
    float *obs = steps ? get(&b, oo, 6 * n, 4, 1, "obs") : NULL;
    double *costs = obs ? get(&b, co, 3 * n, 8, 1, "costs") : NULL;
    double *reward = costs ? get(&b, wo, n, 8, 1, "reward") : NULL;
    unsigned char *term = reward ? get(&b, to, n, 1, 1, "terminated") : NULL;
    unsigned char *trunc = term ? get(&b, tro, n, 1, 1, "truncated") : NULL;
    int64_t *spare = trunc ? PyMem_RawMalloc(n * sizeof(int64_t)) : NULL;
    if (!spare) {
        release(&b);
        return trunc ? PyErr_NoMemory() : NULL;
    }
    threads = clamp_threads(threads, n);
    Py_BEGIN_ALLOW_THREADS
#ifdef _OPENMP
#pragma omp parallel num_threads(threads) if (threads > 1)
#endif
    {
        long lo = 0, m = n;
#ifdef _OPENMP
        if (threads > 1)
            m = chunk_bounds(n, threads, omp_get_thread_num(), &lo);
#endif
        double *from = x, *to_ = y;
        int64_t *count_from = steps, *count_to = spare;
        for (Py_ssize_t k = 0; k < count && m > 0; k++) {
            task_range_f32(a + (k % 16) * 2 * n + 2 * lo, P, from + lo, restart + lo, start + lo,
                           count_from + lo, count_to + lo, limit, to_ + lo, obs + lo, costs + lo,
                           reward + lo, term + lo, trunc + lo, n, m);
            for (long i = lo; i < lo + m; i++)
                restart[i] = term[i] | trunc[i];
            double *t = from;
            from = to_;
            to_ = t;
            int64_t *c = count_from;
            count_from = count_to;
            count_to = c;
        }
    }
    Py_END_ALLOW_THREADS
    PyMem_RawFree(spare);
    release(&b);
    Py_RETURN_NONE;
}

static PyObject *py_info(PyObject *self, PyObject *noargs)
{
#ifdef _OPENMP
    return Py_BuildValue("{s:i,s:i}", "openmp", 1, "max_threads", omp_get_max_threads());
#else
    return Py_BuildValue("{s:i,s:i}", "openmp", 0, "max_threads", 1);
#endif
}

static PyMethodDef methods[] = {
    {"plant_step", py_plant_step, METH_VARARGS,
     "plant_step(plant, x, u, out, n, threads): ExactStep.advance_columns into out."},
    {"stacked_step", py_stacked_step, METH_VARARGS,
     "stacked_step(h, lam, exp_lam, rates, map, x, u, out, n, threads): StackedExactStep.advance_columns."},
    {"task_step", py_task_step, METH_VARARGS,
     "task_step(constants, x, actions, restart, start, steps, steps_out, limit, out, obs, "
     "costs, reward, "
     "terminated, truncated, n, threads) -> bool: the plain task's step; False if an action "
     "is not finite."},
    {"task_one", py_task_one, METH_VARARGS,
     "task_one(constants, x, action, out, obs) -> (cost_error, cost_velocity, cost_effort, "
     "terminated) or None if the action is not finite: one column of task_step."},
    {"reference_loop", py_reference_loop, METH_VARARGS,
     "reference_loop(constants, x, y, actions, restart, start, steps, limit, obs, costs, reward,"
     " terminated, truncated, n, count, threads): count task steps in one C loop."},
    {"info", py_info, METH_NOARGS, "Build facts: OpenMP and its thread count."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_kernel", NULL, -1, methods};

PyMODINIT_FUNC PyInit__kernel(void) { return PyModule_Create(&module); }

/* mt_gym.envs._task_kernel: the envs' compiled step (task_core.h on the plant's exact step),
 * for mt_gym/envs/columns.py, and the tracking references' sinusoids, for
 * mt_gym/envs/variant_batch.py. Arrays come through the buffer protocol
 * (mt_gym/plant/_kernel_args.h).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include "../../plant/_kernel_args.h"
#include "task_core.h"

/* task_step(constants, x, actions, restart, draws, used, steps, limit, out, counts, flags, obs,
 *           n) -> 0 or TASK_NOW_SPENT (done), TASK_BAD_ACTION or TASK_SPENT: for these two the
 * outputs are garbage and must be dropped. draws: (n, block) float64, used and steps: (n,)
 * int64. The outputs come in one array per type, each a C-contiguous stack of rows of n:
 * out (11, n) float64: the new states (6 rows), the costs (3), the reward, the termination
 * charge; counts (2, n) int64: the step counts and the draws used after the step; flags (3, n)
 * bytes: terminated, truncated, done; obs (6, n) float32. Four buffers rather than fourteen:
 * at n = 1 (the single env) getting each buffer costs more than stepping. */
typedef struct {
    const void *a;
    int f32;
    const double *P, *x, *draws;
    const unsigned char *restart;
    const int64_t *used, *steps;
    int64_t *used_out, *steps_out, limit;
    double *y, *costs, *reward, *charge;
    float *obs;
    unsigned char *term, *trunc, *done;
    long n, block;
} TaskArgs;

static int task_run(const TaskArgs *t)
{
    if (t->f32)
        return task_range_f32((const float *)t->a, t->P, t->x, t->restart, t->draws, t->block,
                              t->used, t->used_out, t->steps, t->steps_out, t->limit, t->y,
                              t->obs, t->costs, t->reward, t->charge, t->term, t->trunc, t->done,
                              t->n, t->n);
    return task_range_f64((const double *)t->a, t->P, t->x, t->restart, t->draws, t->block,
                          t->used, t->used_out, t->steps, t->steps_out, t->limit, t->y, t->obs,
                          t->costs, t->reward, t->charge, t->term, t->trunc, t->done, t->n, t->n);
}

static PyObject *py_task_step(PyObject *self, PyObject *args)
{
    PyObject *po, *xo, *ao, *ro, *dro, *uo, *ko, *yo, *cto, *flo, *oo;
    Py_ssize_t n, limit;
    if (!PyArg_ParseTuple(args, "OOOOOOOnOOOOn", &po, &xo, &ao, &ro, &dro, &uo, &ko, &limit,
                          &yo, &cto, &flo, &oo, &n))
        return NULL;
    Buffers b = {.count = 0};
    TaskArgs t = {.limit = limit, .n = n};
    t.P = get(&b, po, P_SIZE + T_SIZE, 8, 0, "constants");
    t.x = t.P ? get(&b, xo, 6 * n, 8, 0, "x") : NULL;
    Py_buffer *av = &b.views[b.count];
    t.a = t.x ? get(&b, ao, 2 * n, 0, 0, "actions") : NULL;
    if (t.a && !(av->itemsize == 4 && av->format && av->format[0] == 'f')
        && !(av->itemsize == 8 && av->format && av->format[0] == 'd')) {
        PyErr_SetString(PyExc_ValueError, "actions: expected float32 or float64");
        t.a = NULL;
    }
    t.restart = t.a ? get(&b, ro, n, 1, 0, "restart") : NULL;
    Py_buffer *dv = &b.views[b.count];
    t.draws = t.restart ? get(&b, dro, n, 8, 0, "draws") : NULL;
    if (t.draws) {
        t.block = (long)(dv->len / 8 / (n > 0 ? n : 1));
        if (t.block < 1 || dv->len != (Py_ssize_t)(8 * n * t.block)) {
            PyErr_SetString(PyExc_ValueError, "draws: expected (n, block) float64");
            t.draws = NULL;
        }
    }
    t.used = t.draws ? get(&b, uo, n, 8, 0, "used") : NULL;
    t.steps = t.used ? get(&b, ko, n, 8, 0, "steps") : NULL;
    t.y = t.steps ? get(&b, yo, 11 * n, 8, 1, "out") : NULL;
    int64_t *counts = t.y ? get(&b, cto, 2 * n, 8, 1, "counts") : NULL;
    unsigned char *flags = counts ? get(&b, flo, 3 * n, 1, 1, "flags") : NULL;
    t.obs = flags ? get(&b, oo, 6 * n, 4, 1, "obs") : NULL;
    if (!t.obs) {
        release(&b);
        return NULL;
    }
    t.costs = t.y + 6 * n, t.reward = t.y + 9 * n, t.charge = t.y + 10 * n;
    t.steps_out = counts, t.used_out = counts + n;
    t.term = flags, t.trunc = flags + n, t.done = flags + 2 * n;
    t.f32 = av->itemsize == 4;
    int spent = 0, code = TASK_SPENT;
    for (long i = 0; i < n; i++)  /* a spent block cannot give a start: refill first */
        spent |= (t.restart[i] != 0) & (t.used[i] >= t.block);
    if (!spent) {
        Py_BEGIN_ALLOW_THREADS
        code = task_run(&t);
        Py_END_ALLOW_THREADS
    }
    release(&b);
    return PyLong_FromLong(code & TASK_BAD_ACTION ? TASK_BAD_ACTION : code);
}

/* reference_values(amplitudes, frequencies, phases, step_size, step_time, t, offset, rate, n, k):
 * ReferenceSignal.offset_and_rate (mt_gym/variants/reference.py) of n signals of k < 8
 * sinusoids each, at the times t (n,), into offset and rate (n,): per signal
 *     r = (t >= t_s ? s : 0) + Σ_j A_j sin(θ_j),   ṙ = Σ_j ((2π f_j) A_j) cos(θ_j),
 *     θ_j = (2π f_j) t + φ_j,
 * with numpy's order of operations (its sums of fewer than 8 terms add them one after the other)
 * and kernel_sincos (mt_gym.portable's sin and cos). One pass, no temporaries. */
static PyObject *py_reference_values(PyObject *self, PyObject *args)
{
    PyObject *ao, *fo, *po, *so, *to, *tt, *oo, *ro;
    Py_ssize_t n, k;
    if (!PyArg_ParseTuple(args, "OOOOOOOOnn", &ao, &fo, &po, &so, &to, &tt, &oo, &ro, &n, &k))
        return NULL;
    if (k < 0 || k >= 8) {
        PyErr_SetString(PyExc_ValueError, "reference_values: k must be in [0, 8)");
        return NULL;
    }
    Buffers b = {.count = 0};
    const double *A = get(&b, ao, n * k, 8, 0, "amplitudes");
    const double *f = A ? get(&b, fo, n * k, 8, 0, "frequencies") : NULL;
    const double *phi = f ? get(&b, po, n * k, 8, 0, "phases") : NULL;
    const double *size = phi ? get(&b, so, n, 8, 0, "step_size") : NULL;
    const double *when = size ? get(&b, to, n, 8, 0, "step_time") : NULL;
    const double *t = when ? get(&b, tt, n, 8, 0, "t") : NULL;
    double *offset = t ? get(&b, oo, n, 8, 1, "offset") : NULL;
    double *rate = offset ? get(&b, ro, n, 8, 1, "rate") : NULL;
    if (!rate) {
        release(&b);
        return NULL;
    }
    const double two_pi = 2.0 * 3.141592653589793;  /* numpy's 2 * np.pi */
    Py_BEGIN_ALLOW_THREADS
    for (long i = 0; i < n; i++) {
        double waves = 0.0, rates = 0.0;  /* numpy's sum of no terms */
        for (long j = 0; j < k; j++) {
            double omega = two_pi * f[i * k + j];
            double angle = omega * t[i] + phi[i * k + j];
            double sin_a, cos_a;
            kernel_sincos(angle, &sin_a, &cos_a);
            double wave = A[i * k + j] * sin_a;
            double slope = omega * A[i * k + j] * cos_a;
            waves = j ? waves + wave : wave;
            rates = j ? rates + slope : slope;
        }
        offset[i] = (t[i] >= when[i] ? size[i] : 0.0) + waves;
        rate[i] = rates;
    }
    Py_END_ALLOW_THREADS
    release(&b);
    Py_RETURN_NONE;
}

static PyMethodDef methods[] = {
    {"task_step", py_task_step, METH_VARARGS,
     "task_step(constants, x, actions, restart, draws, used, steps, limit, out, counts, flags, "
     "obs, n) -> int: the plain task's step; 0, or 1 if an action is not finite, 2 if a "
     "restart's draws are spent."},
    {"reference_values", py_reference_values, METH_VARARGS,
     "reference_values(amplitudes, frequencies, phases, step_size, step_time, t, offset, rate, "
     "n, k): ReferenceSignal.offset_and_rate of n signals of k < 8 sinusoids into offset, rate."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_task_kernel", NULL, -1, methods};

PyMODINIT_FUNC PyInit__task_kernel(void) { return PyModule_Create(&module); }

/* mt_gym._speed_loop: the speed ceiling of `mt-gym bench-env` (mt_gym/speed.py), apart from
 * the envs' module: the envs' task loop (mt_gym/envs/_kernel/task_core.h) run for many steps
 * in C, with no Python between them. Built like the envs' module, with the same flags and
 * instruction-set clones, so that the two loops compile alike.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include "envs/_kernel/task_core.h"
#include "plant/_kernel_args.h"

typedef struct {
    const double *P, *draws;
    double *x, *y, *costs, *reward, *charge;
    const float *a;
    unsigned char *restart, *term, *trunc, *done;
    int64_t *steps, *used, *spare, limit;
    float *obs;
    long n, block, count;
} LoopArgs;

/* `count` steps of all n columns, the states and counts swapped every step. */
static void loop_steps(const LoopArgs *L)
{
    long n = L->n, lo = 0, m = n;
    double *from = L->x, *to = L->y;
    int64_t *count_from = L->steps, *count_to = L->spare;
    int64_t *used_from = L->used, *used_to = L->spare + n;
    for (long k = 0; k < L->count; k++) {
        task_range_f32(L->a + (k % 16) * 2 * n + 2 * lo, L->P, from + lo, L->restart + lo,
                       L->draws + L->block * lo, L->block, used_from + lo, used_to + lo,
                       count_from + lo, count_to + lo, L->limit, to + lo, L->obs + lo,
                       L->costs + lo, L->reward + lo, L->charge + lo, L->term + lo,
                       L->trunc + lo, L->done + lo, n, m);
        for (long i = lo; i < lo + m; i++) {
            L->restart[i] = L->done[i];
            used_to[i] = used_to[i] >= L->block ? 0 : used_to[i];  /* no refill in the loop */
        }
        double *t = from;
        from = to;
        to = t;
        int64_t *c = count_from;
        count_from = count_to;
        count_to = c;
        c = used_from;
        used_from = used_to;
        used_to = c;
    }
}

/* reference_loop(constants, x, y, actions, restart, draws, used, steps, limit, obs, costs,
 *                reward, charge, terminated, truncated, n, count): `count` steps of
 * the plain task in one C loop, no Python between them (the machine's limit that bench-env
 * compares the env with): actions (16, n, 2) float32 used in turn, x and y (6, n) swapped every
 * step, restart = terminated | truncated of the step before (the kernel's `done`), the start
 * errors from the (n, block) draws, each block used again from its start once spent. */
static PyObject *py_reference_loop(PyObject *self, PyObject *args)
{
    PyObject *po, *xo, *yo, *ao, *ro, *dro, *uo, *ko, *oo, *co, *wo, *cho, *to, *tro;
    Py_ssize_t n, limit, count, block;
    if (!PyArg_ParseTuple(args, "OOOOOOnOOnOOOOOOnn", &po, &xo, &yo, &ao, &ro, &dro, &block,
                          &uo, &ko, &limit, &oo, &co, &wo, &cho, &to, &tro, &n, &count))
        return NULL;
    Buffers b = {.count = 0};
    LoopArgs L = {.limit = limit, .n = n, .block = block, .count = count};
    if (block < 1) {
        PyErr_SetString(PyExc_ValueError, "reference_loop: block must be positive");
        return NULL;
    }
    L.P = get(&b, po, P_SIZE + T_SIZE, 8, 0, "constants");
    L.x = L.P ? get(&b, xo, 6 * n, 8, 1, "x") : NULL;
    L.y = L.x ? get(&b, yo, 6 * n, 8, 1, "y") : NULL;
    L.a = L.y ? get(&b, ao, 32 * n, 4, 0, "actions") : NULL;
    L.restart = L.a ? get(&b, ro, n, 1, 1, "restart") : NULL;
    L.draws = L.restart ? get(&b, dro, n * block, 8, 0, "draws") : NULL;
    L.used = L.draws ? get(&b, uo, n, 8, 1, "used") : NULL;
    L.steps = L.used ? get(&b, ko, n, 8, 1, "steps") : NULL;
    L.obs = L.steps ? get(&b, oo, 6 * n, 4, 1, "obs") : NULL;
    L.costs = L.obs ? get(&b, co, 3 * n, 8, 1, "costs") : NULL;
    L.reward = L.costs ? get(&b, wo, n, 8, 1, "reward") : NULL;
    L.charge = L.reward ? get(&b, cho, n, 8, 1, "charge") : NULL;
    L.term = L.charge ? get(&b, to, n, 1, 1, "terminated") : NULL;
    L.trunc = L.term ? get(&b, tro, n, 1, 1, "truncated") : NULL;
    /* the other step counts and draw counts, and the done flags */
    L.spare = L.trunc ? PyMem_RawMalloc(2 * n * sizeof(int64_t) + n) : NULL;
    if (!L.spare) {
        release(&b);
        return L.trunc ? PyErr_NoMemory() : NULL;
    }
    L.done = (unsigned char *)(L.spare + 2 * n);
    for (long i = 0; i < n; i++)  /* as in the loop: a spent block is used again */
        L.used[i] = L.used[i] >= block ? 0 : L.used[i];
    Py_BEGIN_ALLOW_THREADS
    loop_steps(&L);
    Py_END_ALLOW_THREADS
    PyMem_RawFree(L.spare);
    release(&b);
    Py_RETURN_NONE;
}

static PyMethodDef methods[] = {
    {"reference_loop", py_reference_loop, METH_VARARGS,
     "reference_loop(constants, x, y, actions, restart, draws, block, used, steps, limit, obs, "
     "costs, reward, charge, terminated, truncated, n, count): count task steps in one C loop."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_speed_loop", NULL, -1, methods};

PyMODINIT_FUNC PyInit__speed_loop(void) { return PyModule_Create(&module); }

/* mt_gym.plant._kernel: the compiled exact step (see _kernel_core.h), for mt_gym/plant/compiled.py.
 *
 * Python passes every array through the buffer protocol (no numpy headers needed to build);
 * compiled.py checks shapes, dtypes and contiguity before calling, and this file checks only
 * the sizes it reads or writes. The loops are compiled for several instruction sets
 * (target_clones, chosen when the module loads, so the built file runs on any x86-64) and split
 * over a pool of helper threads when asked (POSIX threads; elsewhere they run on the caller).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <math.h>

#include "_kernel_core.h"

#if defined(__unix__) || defined(__APPLE__)
#define MT_GYM_POOL 1  /* helper threads (POSIX); elsewhere every loop runs on the caller */
#endif

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && !defined(MT_GYM_NO_CLONES)
/* the x86-64 micro-architecture levels: AVX-512 (F, BW, DQ, VL), AVX2, SSE2 */
#define CLONES __attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
#else
#define CLONES
#endif

/* ---- loops over a range of columns [0, n) of arrays whose rows are ld apart ----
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

/* What a task step answers (task_step): an action that is not finite (the outputs are garbage);
 * a restart that met a spent block of draws (nothing computed: refill it and call again); done,
 * with some block now spent (refill those before the next step, so that it need not call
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
/* in blocks of TASK_BLOCK columns (_kernel_core.h, task_block), whose actions (as doubles),
 * restart flags (as ints) and start errors are first copied into the block's own arrays: the
 * loop over a block then holds no type narrower than an int or a float; the next block's start
 * errors are fetched from memory meanwhile */
#define TASK_RANGE(NAME, ATYPE)                                                              \
    CLONES static int NAME(const ATYPE *restrict a, TASK_ARGS)                               \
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

/* ---- threads: a pool whose helpers join a loop only if they are running ----
 *
 * A call splits its n columns into chunks (multiples of 8 columns); the calling thread and up
 * to threads - 1 helpers claim chunks from one atomic ticket until none is left, and the call
 * returns once every claimed chunk is done. The caller never waits for a helper that has not
 * started: where the machine's cores are busy with other work, a helper that is not scheduled
 * in time simply claims nothing and the caller runs the loop alone (an OpenMP parallel region
 * instead ends in a barrier that every thread of the team must reach, so a descheduled thread
 * stalls the step for a scheduler time slice: many times the step itself at a few thousand
 * columns). Idle helpers spin for a short while for the next call, then sleep on a condition
 * variable, so an idle env uses no CPU. Which thread runs a chunk changes no bit of it. */

typedef int (*range_fn)(const void *args, long lo, long m);

#ifdef MT_GYM_POOL
#include <pthread.h>
#include <stdatomic.h>
#include <time.h>

enum { MAX_HELPERS = 63, SPIN_NS = 50000 };  /* 50 µs of spinning, then sleep */

typedef struct {
    pthread_mutex_t call, lock;   /* one call at a time (the GIL is released); the job */
    pthread_cond_t wake, done;
    int helpers, sleeping;        /* started helpers; those waiting on `wake` */
    /* the current job, written under `lock` before its ticket is published */
    range_fn fn;
    const void *args;
    long n, chunk, chunks;
    int allowed;                   /* helpers that may join it: threads - 1 */
    _Atomic uint64_t ticket;       /* job number << 32 | next chunk */
    atomic_long finished;          /* chunks done */
    atomic_int bad;
} Pool;

static Pool pool = {PTHREAD_MUTEX_INITIALIZER, PTHREAD_MUTEX_INITIALIZER,
                    PTHREAD_COND_INITIALIZER, PTHREAD_COND_INITIALIZER};

/* What the loops ran, for pool_stats: columns and nanoseconds inside the loop, [0] by calling
 * threads, [1] by helpers. Two clock reads a chunk (some 20 µs of work at the least) tell a
 * helper that shares its core's execution units with the caller (each column then takes about
 * twice as long as on one thread) from one that did not get a core in time (few columns). */
static atomic_long stat_columns[2], stat_ns[2];

static inline void cpu_relax(void)
{
#if defined(__x86_64__) || defined(__i386__)
    __builtin_ia32_pause();
#endif
}

static long now_ns(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (long)t.tv_sec * 1000000000L + t.tv_nsec;
}

/* fn over [lo, lo + m), counted in the statistics of `who` (0: a caller, 1: a helper). */
static int run_counted(range_fn fn, const void *args, long lo, long m, int who)
{
    long start = now_ns();
    int bad = fn(args, lo, m);
    atomic_fetch_add_explicit(&stat_ns[who], now_ns() - start, memory_order_relaxed);
    atomic_fetch_add_explicit(&stat_columns[who], m, memory_order_relaxed);
    return bad;
}

/* Claim and run chunks of job `job` until none is left; returns the chunks run. */
static long run_chunks(uint64_t job, range_fn fn, const void *args, long n, long chunk,
                       long chunks, int who)
{
    long ran = 0;
    int bad = 0;
    uint64_t t = atomic_load(&pool.ticket);
    while ((t >> 32) == job && (long)(t & 0xffffffffu) < chunks) {
        if (!atomic_compare_exchange_weak(&pool.ticket, &t, t + 1))
            continue;  /* t now holds the current ticket */
        long lo = (long)(t & 0xffffffffu) * chunk;
        bad |= run_counted(fn, args, lo, lo + chunk < n ? chunk : n - lo, who);
        ran++;
        t = atomic_load(&pool.ticket);
    }
    if (bad)
        atomic_fetch_or(&pool.bad, bad);
    return ran;
}

static void *helper_main(void *arg)
{
    int index = (int)(intptr_t)arg;
    uint64_t seen = 0;  /* the job number last looked at */
    for (;;) {
        /* spin briefly for the next job, then sleep until one is published */
        long until = now_ns() + SPIN_NS;
        while ((atomic_load(&pool.ticket) >> 32) == seen && now_ns() < until)
            for (int k = 0; k < 64; k++)
                cpu_relax();
        pthread_mutex_lock(&pool.lock);
        while ((atomic_load(&pool.ticket) >> 32) == seen) {
            pool.sleeping++;
            pthread_cond_wait(&pool.wake, &pool.lock);
            pool.sleeping--;
        }
        uint64_t job = atomic_load(&pool.ticket) >> 32;
        range_fn fn = pool.fn;
        const void *args = pool.args;
        long n = pool.n, chunk = pool.chunk, chunks = pool.chunks;
        int allowed = index < pool.allowed;
        pthread_mutex_unlock(&pool.lock);
        seen = job;
        if (!allowed)
            continue;
        /* a chunk claimed under this job number belongs to a job still running: its caller
         * waits for it, so fn and args are valid */
        long ran = run_chunks(job, fn, args, n, chunk, chunks, 1);
        if (ran && atomic_fetch_add(&pool.finished, ran) + ran == chunks) {
            pthread_mutex_lock(&pool.lock);
            pthread_cond_broadcast(&pool.done);
            pthread_mutex_unlock(&pool.lock);
        }
    }
    return NULL;
}

/* A forked child has none of the parent's helpers, and may have copied a held lock. */
static void pool_after_fork(void)
{
    pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;
    pthread_cond_t cond = PTHREAD_COND_INITIALIZER;
    pool.call = pool.lock = lock;
    pool.wake = pool.done = cond;
    pool.helpers = pool.sleeping = 0;
}

/* Start helpers up to `count` (under pool.lock); fewer where a thread cannot be created. */
static void start_helpers(int count)
{
    static int registered = 0;
    if (!registered) {
        pthread_atfork(NULL, NULL, pool_after_fork);
        registered = 1;
    }
    while (pool.helpers < count) {
        pthread_t thread;
        pthread_attr_t attr;
        pthread_attr_init(&attr);
        pthread_attr_setdetachstate(&attr, PTHREAD_CREATE_DETACHED);
        int failed = pthread_create(&thread, &attr, helper_main, (void *)(intptr_t)pool.helpers);
        pthread_attr_destroy(&attr);
        if (failed)
            break;
        pool.helpers++;
    }
}

/* Run fn over [0, n) in chunks of `chunk` columns on up to `threads` threads; returns the
 * OR of fn's results. */
static int dispatch(range_fn fn, const void *args, long n, long chunk, int threads)
{
    long chunks = (n + chunk - 1) / chunk;
    if (threads <= 1 || chunks <= 1)
        return run_counted(fn, args, 0, n, 0);
    pthread_mutex_lock(&pool.call);
    pthread_mutex_lock(&pool.lock);
    int helpers = threads - 1 < MAX_HELPERS ? threads - 1 : MAX_HELPERS;
    start_helpers(helpers);
    uint64_t job = (atomic_load(&pool.ticket) >> 32) + 1;
    pool.fn = fn, pool.args = args, pool.n = n, pool.chunk = chunk, pool.chunks = chunks;
    pool.allowed = helpers;
    atomic_store(&pool.finished, 0);
    atomic_store(&pool.bad, 0);
    atomic_store(&pool.ticket, job << 32);  /* publish: helpers may claim from here */
    if (pool.sleeping)
        pthread_cond_broadcast(&pool.wake);
    pthread_mutex_unlock(&pool.lock);
    long ran = run_chunks(job, fn, args, n, chunk, chunks, 0);
    /* every chunk is claimed now; wait for those that helpers are running */
    if (atomic_fetch_add(&pool.finished, ran) + ran != chunks) {
        long until = now_ns() + SPIN_NS;
        while (atomic_load(&pool.finished) != chunks && now_ns() < until)
            cpu_relax();
        pthread_mutex_lock(&pool.lock);
        while (atomic_load(&pool.finished) != chunks)
            pthread_cond_wait(&pool.done, &pool.lock);
        pthread_mutex_unlock(&pool.lock);
    }
    int bad = atomic_load(&pool.bad);
    pthread_mutex_unlock(&pool.call);
    return bad;
}
#else
static int dispatch(range_fn fn, const void *args, long n, long chunk, int threads)
{
    (void)chunk;
    (void)threads;
    return fn(args, 0, n);
}
#endif

/* Columns per chunk: about sixteen chunks a thread, so that a helper that starts late still
 * takes a share and one that loses its core mid-chunk holds up the caller for little work; at
 * least 512 columns (some 20 µs), a multiple of 8 (whole cache lines). */
static long chunk_size(long n, int threads)
{
    long size = (n + 16L * threads - 1) / (16L * threads);
    size = size < 512 ? 512 : size;
    return (size + 7) / 8 * 8;
}

static int clamp_threads(int threads, long n)
{
    if (threads < 1)
        threads = 1;
    long most = (n + 1023) / 1024;  /* below ~1000 columns a thread costs more than it saves */
    return threads > most ? (int)most : threads;
}

/* ---- argument helpers ---- */

typedef struct {
    Py_buffer views[24];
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

/* plant_step(P, constants, x, u, out, n, threads): ExactStep.advance_columns (P: the packed
 * plant; constants None) or StackedExactStep.advance_columns (P: [h]; constants: the (n, S_SIZE)
 * rows of StackedExactStep.kernel_constants) into out. */
typedef struct {
    const double *P, *C, *x, *u;
    double *y;
    long n;
} PlantArgs;

static int plant_chunk(const void *args, long lo, long m)
{
    const PlantArgs *a = args;
    plant_range(a->P, a->x + lo, a->u + lo, a->y + lo, a->n, m);
    return 0;
}

static int stacked_chunk(const void *args, long lo, long m)
{
    const PlantArgs *a = args;
    stacked_range(a->P, a->C + S_SIZE * lo, a->x + lo, a->u + lo, a->y + lo, a->n, m);
    return 0;
}

static PyObject *py_plant_step(PyObject *self, PyObject *args)
{
    PyObject *po, *co, *xo, *uo, *yo;
    Py_ssize_t n;
    int threads;
    if (!PyArg_ParseTuple(args, "OOOOOni", &po, &co, &xo, &uo, &yo, &n, &threads))
        return NULL;
    int stacked = co != Py_None;
    Buffers b = {.count = 0};
    PlantArgs a = {.n = n};
    a.P = get(&b, po, stacked ? 1 : P_SIZE, 8, 0, "plant");
    if (stacked)
        a.C = a.P ? get(&b, co, S_SIZE * n, 8, 0, "constants") : NULL;
    int ok = stacked ? a.C != NULL : a.P != NULL;
    a.x = ok ? get(&b, xo, 6 * n, 8, 0, "x") : NULL;
    a.u = a.x ? get(&b, uo, 2 * n, 8, 0, "u") : NULL;
    a.y = a.u ? get(&b, yo, 6 * n, 8, 1, "out") : NULL;
    if (!a.y) {
        release(&b);
        return NULL;
    }
    threads = clamp_threads(threads, n);
    Py_BEGIN_ALLOW_THREADS
    dispatch(stacked ? stacked_chunk : plant_chunk, &a, n, chunk_size(n, threads), threads);
    Py_END_ALLOW_THREADS
    release(&b);
    Py_RETURN_NONE;
}

/* task_step(constants, x, actions, restart, draws, used, used_out, steps, steps_out, limit, out,
 *           obs, costs, reward, charge, terminated, truncated, done, n, threads) -> 0 or
 * TASK_NOW_SPENT (done), TASK_BAD_ACTION or TASK_SPENT: for these two the outputs, steps_out
 * and used_out included, are garbage and must be dropped. draws: (n, block) float64, used:
 * (n,) int64. */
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

static int task_chunk(const void *args, long lo, long m)
{
    const TaskArgs *t = args;
    if (t->f32)
        return task_range_f32((const float *)t->a + 2 * lo, t->P, t->x + lo, t->restart + lo,
                              t->draws + t->block * lo, t->block, t->used + lo,
                              t->used_out + lo, t->steps + lo, t->steps_out + lo, t->limit,
                              t->y + lo, t->obs + lo, t->costs + lo, t->reward + lo,
                              t->charge + lo, t->term + lo, t->trunc + lo, t->done + lo, t->n,
                              m);
    return task_range_f64((const double *)t->a + 2 * lo, t->P, t->x + lo, t->restart + lo,
                          t->draws + t->block * lo, t->block, t->used + lo, t->used_out + lo,
                          t->steps + lo, t->steps_out + lo, t->limit, t->y + lo, t->obs + lo,
                          t->costs + lo, t->reward + lo, t->charge + lo, t->term + lo,
                          t->trunc + lo, t->done + lo, t->n, m);
}

static PyObject *py_task_step(PyObject *self, PyObject *args)
{
    PyObject *po, *xo, *ao, *ro, *dro, *uo, *uo2, *ko, *ko2, *yo, *oo, *co, *wo, *cho, *to, *tro,
        *dno;
    Py_ssize_t n, limit;
    int threads;
    if (!PyArg_ParseTuple(args, "OOOOOOOOOnOOOOOOOOni", &po, &xo, &ao, &ro, &dro, &uo, &uo2,
                          &ko, &ko2, &limit, &yo, &oo, &co, &wo, &cho, &to, &tro, &dno, &n,
                          &threads))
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
    t.used_out = t.used ? get(&b, uo2, n, 8, 1, "used_out") : NULL;
    t.steps = t.used_out ? get(&b, ko, n, 8, 0, "steps") : NULL;
    t.steps_out = t.steps ? get(&b, ko2, n, 8, 1, "steps_out") : NULL;
    t.y = t.steps_out ? get(&b, yo, 6 * n, 8, 1, "out") : NULL;
    t.obs = t.y ? get(&b, oo, 6 * n, 4, 1, "obs") : NULL;
    t.costs = t.obs ? get(&b, co, 3 * n, 8, 1, "costs") : NULL;
    t.reward = t.costs ? get(&b, wo, n, 8, 1, "reward") : NULL;
    t.charge = t.reward ? get(&b, cho, n, 8, 1, "charge") : NULL;
    t.term = t.charge ? get(&b, to, n, 1, 1, "terminated") : NULL;
    t.trunc = t.term ? get(&b, tro, n, 1, 1, "truncated") : NULL;
    t.done = t.trunc ? get(&b, dno, n, 1, 1, "done") : NULL;
    if (!t.done) {
        release(&b);
        return NULL;
    }
    t.f32 = av->itemsize == 4;
    int spent = 0, code = TASK_SPENT;
    for (long i = 0; i < n; i++)  /* a spent block cannot give a start: refill first */
        spent |= (t.restart[i] != 0) & (t.used[i] >= t.block);
    if (!spent) {
        threads = clamp_threads(threads, n);
        Py_BEGIN_ALLOW_THREADS
        code = dispatch(task_chunk, &t, n, chunk_size(n, threads), threads);
        Py_END_ALLOW_THREADS
    }
    release(&b);
    return PyLong_FromLong(code & TASK_BAD_ACTION ? TASK_BAD_ACTION : code);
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
    unsigned char restart = 0, term, trunc, done;
    double draw = 0.0, costs[3], reward, charge;
    int64_t used = 0, used_out, steps = 0, steps_out;
    /* limit INT64_MAX: no truncation, and the charge it computes (INT64_MAX - 1 steps left) is
     * not used: the single env charges a termination itself */
    int bad = av->itemsize == 4
                  ? task_range_f32(a, P, x, &restart, &draw, 1, &used, &used_out, &steps,
                                   &steps_out, INT64_MAX, y, obs, costs, &reward, &charge, &term,
                                   &trunc, &done, 1, 1)
                  : task_range_f64(a, P, x, &restart, &draw, 1, &used, &used_out, &steps,
                                   &steps_out, INT64_MAX, y, obs, costs, &reward, &charge, &term,
                                   &trunc, &done, 1, 1);
    release(&b);
    if (bad & TASK_BAD_ACTION)
        Py_RETURN_NONE;
    return Py_BuildValue("(dddO)", costs[0], costs[1], costs[2], term ? Py_True : Py_False);
}

typedef struct {
    const double *P, *draws;
    double *x, *y, *costs, *reward, *charge;
    const float *a;
    unsigned char *restart, *term, *trunc, *done;
    int64_t *steps, *used, *spare, limit;
    float *obs;
    long n, block, count;
} LoopArgs;

/* `count` steps of columns [lo, lo + m): no column depends on another, so a chunk runs all its
 * steps without waiting for the rest. */
static int loop_chunk(const void *args, long lo, long m)
{
    const LoopArgs *L = args;
    long n = L->n;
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
    return 0;
}

/* reference_loop(constants, x, y, actions, restart, draws, used, steps, limit, obs, costs,
 *                reward, charge, terminated, truncated, n, count, threads): `count` steps of
 * the plain task in one C loop, no Python between them (the machine's limit that bench-env
 * compares the env with): actions (16, n, 2) float32 used in turn, x and y (6, n) swapped every
 * step, restart = terminated | truncated of the step before (the kernel's `done`), the start
 * errors from the (n, block) draws, each block used again from its start once spent. */
static PyObject *py_reference_loop(PyObject *self, PyObject *args)
{
    PyObject *po, *xo, *yo, *ao, *ro, *dro, *uo, *ko, *oo, *co, *wo, *cho, *to, *tro;
    Py_ssize_t n, limit, count, block;
    int threads;
    if (!PyArg_ParseTuple(args, "OOOOOOnOOnOOOOOOnni", &po, &xo, &yo, &ao, &ro, &dro, &block,
                          &uo, &ko, &limit, &oo, &co, &wo, &cho, &to, &tro, &n, &count,
                          &threads))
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
    threads = clamp_threads(threads, n);
    Py_BEGIN_ALLOW_THREADS
    /* one chunk a thread: each runs all the steps of its columns */
    dispatch(loop_chunk, &L, n, (n + 8L * threads - 1) / (8L * threads) * 8, threads);
    Py_END_ALLOW_THREADS
    PyMem_RawFree(L.spare);
    release(&b);
    Py_RETURN_NONE;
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

static PyObject *py_pool_stats(PyObject *self, PyObject *noargs)
{
#ifdef MT_GYM_POOL
    return Py_BuildValue("{s:l,s:l,s:l,s:l}", "caller_columns", atomic_load(&stat_columns[0]),
                         "caller_ns", atomic_load(&stat_ns[0]),
                         "helper_columns", atomic_load(&stat_columns[1]),
                         "helper_ns", atomic_load(&stat_ns[1]));
#else
    Py_RETURN_NONE;
#endif
}

static PyObject *py_info(PyObject *self, PyObject *noargs)
{
#ifdef MT_GYM_POOL
    return Py_BuildValue("{s:i,s:i}", "threads", 1, "max_threads", MAX_HELPERS + 1);
#else
    return Py_BuildValue("{s:i,s:i}", "threads", 0, "max_threads", 1);
#endif
}

static PyMethodDef methods[] = {
    {"plant_step", py_plant_step, METH_VARARGS,
     "plant_step(plant, constants, x, u, out, n, threads): "
     "ExactStep.advance_columns (constants None) or "
     "StackedExactStep.advance_columns (plant [h], constants (n, 70)) into out."},
    {"task_step", py_task_step, METH_VARARGS,
     "task_step(constants, x, actions, restart, draws, used, used_out, steps, steps_out, limit, "
     "out, obs, costs, reward, charge, terminated, truncated, done, n, threads) -> int: the "
     "plain task's step; 0, or 1 if an action is not finite, 2 if a restart's draws are spent."},
    {"task_one", py_task_one, METH_VARARGS,
     "task_one(constants, x, action, out, obs) -> (cost_error, cost_velocity, cost_effort, "
     "terminated) or None if the action is not finite: one column of task_step."},
    {"reference_loop", py_reference_loop, METH_VARARGS,
     "reference_loop(constants, x, y, actions, restart, draws, block, used, steps, limit, obs, "
     "costs, reward, charge, terminated, truncated, n, count, threads): count task steps in one "
     "C loop."},
    {"reference_values", py_reference_values, METH_VARARGS,
     "reference_values(amplitudes, frequencies, phases, step_size, step_time, t, offset, rate, "
     "n, k): ReferenceSignal.offset_and_rate of n signals of k < 8 sinusoids into offset, rate."},
    {"info", py_info, METH_NOARGS, "Build facts: helper threads and the most threads a call uses."},
    {"pool_stats", py_pool_stats, METH_NOARGS,
     "pool_stats() -> {caller_columns, caller_ns, helper_columns, helper_ns}: columns run and "
     "nanoseconds inside the loops since the module loaded, by calling threads and by helpers "
     "(None without threads)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_kernel", NULL, -1, methods};

PyMODINIT_FUNC PyInit__kernel(void) { return PyModule_Create(&module); }

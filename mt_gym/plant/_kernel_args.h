/* Arrays from Python through the buffer protocol, for the compiled modules (_kernel.c here,
 * mt_gym/envs/_kernel/task.c, mt_gym/_speed_loop.c): no numpy headers are needed to build them.
 * The Python side checks shapes, dtypes and contiguity before calling; these helpers check only
 * the sizes a loop reads or writes, so that a wrong call raises instead of reading past an end.
 * Include after Python.h. */
#ifndef MT_GYM_KERNEL_ARGS_H
#define MT_GYM_KERNEL_ARGS_H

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

/* Get a C-contiguous buffer of at least `items` items of `itemsize` bytes (0: any size, which
 * the caller checks). */
static void *get(Buffers *b, PyObject *obj, Py_ssize_t items, Py_ssize_t itemsize, int writable,
                 const char *name)
{
    Py_buffer *v = &b->views[b->count];
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, v, flags) < 0)
        return NULL;
    b->count++;
    if (itemsize == 0)
        itemsize = v->itemsize;
    if (v->itemsize != itemsize || v->len < items * itemsize) {
        PyErr_Format(PyExc_ValueError, "%s: expected %zd items of %zd bytes", name, items,
                     itemsize);
        return NULL;
    }
    return v->buf;
}

#endif

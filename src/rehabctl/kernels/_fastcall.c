/* Thin CPython front end for rehabctl kernels: copy arguments into a kernel's packed input
 * buffer and call it, in one C call.
 *
 * Why not ctypes alone: a ctypes call costs ~0.5 us and each numpy slice assignment another
 * ~0.4 us, several times the cost of the kernel itself; this caller does both in ~0.1 us.
 * It never allocates: arguments are read through the buffer protocol and the kernel writes
 * into buffers owned by the Python Kernel object (kept alive here).
 *
 * Caller(fn_address, in_buf, p_buf, out_buf, work_buf, offsets, sizes)
 * caller(*args) -> int status
 *   args[i] is copied to in_buf[offsets[i] : offsets[i] + sizes[i]]; it must be a C-contiguous
 *   float64 buffer of exactly sizes[i] elements, or a Python float when sizes[i] == 1.
 *   Returns the kernel's status, or -(1000 + i) when args[i] is of another type or size (the
 *   Python side then converts it, or raises an error that names the argument).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <string.h>

typedef int (*kernel_fn)(const double *, const double *, double *, double *);

#define MAX_PORTS 16

typedef struct {
    PyObject_HEAD
    kernel_fn fn;
    Py_buffer bufs[4];
    int n_bufs;
    double *in, *p, *out, *work;
    Py_ssize_t n_ports;
    Py_ssize_t offsets[MAX_PORTS];
    Py_ssize_t sizes[MAX_PORTS];
} Caller;

static void Caller_dealloc(Caller *self) {
    for (int i = 0; i < self->n_bufs; ++i) PyBuffer_Release(&self->bufs[i]);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static int Caller_init(Caller *self, PyObject *args, PyObject *kwds) {
    PyObject *addr, *objs[4], *offs, *sizes;
    if (!PyArg_ParseTuple(args, "OOOOOOO", &addr, &objs[0], &objs[1], &objs[2], &objs[3],
                          &offs, &sizes))
        return -1;
    void *fp = PyLong_AsVoidPtr(addr);
    if (fp == NULL) {
        if (!PyErr_Occurred()) PyErr_SetString(PyExc_ValueError, "null kernel address");
        return -1;
    }
    self->fn = (kernel_fn)fp;
    for (int i = 0; i < 4; ++i) {
        if (PyObject_GetBuffer(objs[i], &self->bufs[i], PyBUF_C_CONTIGUOUS | PyBUF_WRITABLE) < 0)
            return -1;
        self->n_bufs = i + 1;
    }
    self->in = (double *)self->bufs[0].buf;
    self->p = (double *)self->bufs[1].buf;
    self->out = (double *)self->bufs[2].buf;
    self->work = (double *)self->bufs[3].buf;
    Py_ssize_t n = PySequence_Size(offs);
    if (n < 0 || n > MAX_PORTS || PySequence_Size(sizes) != n) {
        PyErr_SetString(PyExc_ValueError, "offsets/sizes must be sequences of equal length <= 16");
        return -1;
    }
    self->n_ports = n;
    for (Py_ssize_t i = 0; i < n; ++i) {
        PyObject *o = PySequence_GetItem(offs, i), *s = PySequence_GetItem(sizes, i);
        self->offsets[i] = PyLong_AsSsize_t(o);
        self->sizes[i] = PyLong_AsSsize_t(s);
        Py_XDECREF(o);
        Py_XDECREF(s);
        if (PyErr_Occurred()) return -1;
        if (self->offsets[i] < 0 || self->sizes[i] < 0 ||
            (self->offsets[i] + self->sizes[i]) * (Py_ssize_t)sizeof(double) > self->bufs[0].len) {
            PyErr_SetString(PyExc_ValueError, "port outside the input buffer");
            return -1;
        }
    }
    return 0;
}

static PyObject *Caller_call(Caller *self, PyObject *args, PyObject *kwds) {
    Py_ssize_t nargs = PyTuple_GET_SIZE(args);
    if (nargs > self->n_ports) {
        PyErr_SetString(PyExc_TypeError, "too many arguments for this kernel");
        return NULL;
    }
    for (Py_ssize_t i = 0; i < nargs; ++i) {
        PyObject *a = PyTuple_GET_ITEM(args, i);
        double *dst = self->in + self->offsets[i];
        Py_ssize_t size = self->sizes[i];
        if (PyFloat_CheckExact(a)) {
            if (size != 1) return PyLong_FromLong(-(1000 + (long)i));
            *dst = PyFloat_AS_DOUBLE(a);
            continue;
        }
        Py_buffer view;
        if (PyObject_GetBuffer(a, &view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0) {
            PyErr_Clear();
            return PyLong_FromLong(-(1000 + (long)i));
        }
        int ok = view.itemsize == 8 && view.len == size * 8 && view.format != NULL &&
                 (view.ndim == 1 || (view.ndim == 0 && size == 1)) &&
                 (strcmp(view.format, "d") == 0 || strcmp(view.format, "<d") == 0 ||
                  strcmp(view.format, "=d") == 0);
        if (ok) memcpy(dst, view.buf, (size_t)view.len);
        PyBuffer_Release(&view);
        if (!ok) return PyLong_FromLong(-(1000 + (long)i));
    }
    return PyLong_FromLong(self->fn(self->in, self->p, self->out, self->work));
}

static PyTypeObject CallerType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "rehabctl.kernels._fastcall.Caller",
    .tp_basicsize = sizeof(Caller),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)Caller_init,
    .tp_dealloc = (destructor)Caller_dealloc,
    .tp_call = (ternaryfunc)Caller_call,
    .tp_doc = "Copy arguments into a kernel's packed input buffer and call it.",
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_fastcall", NULL, -1, NULL};

PyMODINIT_FUNC PyInit__fastcall(void) {
    if (PyType_Ready(&CallerType) < 0) return NULL;
    PyObject *m = PyModule_Create(&module);
    if (m == NULL) return NULL;
    Py_INCREF(&CallerType);
    if (PyModule_AddObject(m, "Caller", (PyObject *)&CallerType) < 0) {
        Py_DECREF(&CallerType);
        Py_DECREF(m);
        return NULL;
    }
    return m;
}

/*
 * cgdsl.kernel.subdivision.cc_kernels: optional compiled loops of the Catmull-Clark rule.
 *
 * Role: the index gathers of the all-quad subdivision matrix (catmull_clark.py's CSR
 * layout), the quad-split fine topology of a closed all-quad mesh (quad_split.py), and
 * a (n, 3) CSR product, written as plain loops over arrays handed in through the buffer
 * protocol. Every weight is either copied from an array numpy computed or formed by the
 * same IEEE double operations in the same order as the numpy code (built with
 * -ffp-contract=off: no fused multiply-add), so both paths give byte-identical results;
 * the numpy code stays the reference and the fallback when this module is not built.
 *
 * Must not: allocate Python objects other than its return value, call back into Python,
 * do I/O, or depend on numpy's C API (buffers only, so the build needs no numpy headers).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stdint.h>
#include <string.h>

typedef int64_t i64;
typedef int32_t i32;

/* Get a C-contiguous buffer of at least min_bytes; writable if asked. */
static int get_buf(PyObject *obj, Py_buffer *view, int writable, Py_ssize_t min_bytes,
                   const char *what) {
    int flags = PyBUF_C_CONTIGUOUS | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, view, flags) < 0) return -1;
    if (view->len < min_bytes) {
        PyErr_Format(PyExc_ValueError, "cc_kernels: buffer %s too small (%zd < %zd bytes)",
                     what, view->len, min_bytes);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

#define NBUF_QM 19

/* Next / previous corner of corner h in an all-quad mesh (face f owns corners 4f..4f+3). */
static inline i64 qnext(i64 h) { return (h & ~(i64)3) | ((h + 1) & 3); }
static inline i64 qprev(i64 h) { return (h & ~(i64)3) | ((h + 3) & 3); }

/*
 * quad_matrix_fill(fv, nxt, prv, edge_corners, ring_off, ring, corner_edge, is_b, v_ptr,
 *                  alpha, w_corner, w_smooth, w_crease, use_p, p_sharp, c_sharp,
 *                  has_crease, indices, data, indptr)
 * alpha (E) is the edge's crease-mask weight; the w_* (V) are the vertex mask weights of
 * catmull_clark._vertex_weights. corner_edge, p_sharp, c_sharp are read only when
 * has_crease (else pass any buffer).
 * Integer inputs int64, flags uint8, weights float64; outputs int32 indices/indptr and
 * float64 data (sizes checked against F = len(fv) / 4, E, V). Every face must be a quad:
 * next/prev corners follow from that (nxt and prv are accepted and not read: pass fv).
 */
static PyObject *quad_matrix_fill(PyObject *self, PyObject *args) {
    PyObject *o[NBUF_QM];
    int has_crease;
    if (!PyArg_ParseTuple(args, "OOOOOOOOOOOOOOOOiOOO", &o[0], &o[1], &o[2], &o[3], &o[4],
                          &o[5], &o[6], &o[7], &o[8], &o[9], &o[10], &o[11], &o[12], &o[13],
                          &o[14], &o[15], &has_crease, &o[16], &o[17], &o[18]))
        return NULL;
    Py_buffer b[NBUF_QM];
    int got = 0;
    /* sizes: read fv/edge_corners/ring_off first */
    Py_buffer probe;
    if (PyObject_GetBuffer(o[0], &probe, PyBUF_C_CONTIGUOUS) < 0) return NULL;
    Py_ssize_t H = probe.len / 8;
    PyBuffer_Release(&probe);
    if (PyObject_GetBuffer(o[3], &probe, PyBUF_C_CONTIGUOUS) < 0) return NULL;
    Py_ssize_t E = probe.len / 16;
    PyBuffer_Release(&probe);
    if (PyObject_GetBuffer(o[4], &probe, PyBUF_C_CONTIGUOUS) < 0) return NULL;
    Py_ssize_t V = probe.len / 8 - 1;
    PyBuffer_Release(&probe);
    Py_ssize_t F = H / 4;
    if (V < 0 || H != 4 * F) {
        PyErr_SetString(PyExc_ValueError, "cc_kernels: not an all-quad mesh");
        return NULL;
    }
    const Py_ssize_t need[NBUF_QM] = {
        8 * H, 0, 0, 16 * E, 8 * (V + 1), 8 * H, has_crease ? 8 * H : 0, V, 8 * (V + 1),
        8 * E, 8 * V, 8 * V, 8 * V, V, has_crease ? E : 0, has_crease ? E : 0, 0, 0,
        4 * (F + E + V + 1)};
    for (; got < NBUF_QM; got++) {
        if (get_buf(o[got], &b[got], got >= 16, need[got], "argument") < 0) goto fail;
    }
    {
        const i64 *fv = b[0].buf, *ec = b[3].buf;
        const i64 *off = b[4].buf, *ring = b[5].buf, *ce = b[6].buf;
        const uint8_t *is_b = b[7].buf;
        const i64 *v_ptr = b[8].buf;
        const double *alpha = b[9].buf, *wco = b[10].buf, *wsm = b[11].buf,
                     *wc = b[12].buf;
        const uint8_t *use_p = b[13].buf, *p_sharp = b[14].buf, *c_sharp = b[15].buf;
        i64 nnz = 4 * (i64)F + 6 * (i64)E + v_ptr[V];
        if (b[16].len < 4 * nnz || b[17].len < 8 * nnz) {
            PyErr_SetString(PyExc_ValueError, "cc_kernels: output buffers too small");
            goto fail;
        }
        i32 *idx = b[16].buf, *ip = b[18].buf;
        double *dat = b[17].buf;
        Py_BEGIN_ALLOW_THREADS
        for (Py_ssize_t f = 0; f < F; f++) {
            ip[f] = (i32)(4 * f);
            for (int j = 0; j < 4; j++) {
                idx[4 * f + j] = (i32)fv[4 * f + j];
                dat[4 * f + j] = 0.25;
            }
        }
        i64 base = 4 * (i64)F;
        for (Py_ssize_t e = 0; e < E; e++) {
            i64 a = ec[2 * e], bb = ec[2 * e + 1];
            i64 bs = bb >= 0 ? bb : a;
            i64 na = qnext(a), nb = qnext(bs);
            i64 p = base + 6 * (i64)e;
            ip[F + e] = (i32)p;
            idx[p] = (i32)fv[a];
            idx[p + 1] = (i32)fv[na];
            idx[p + 2] = (i32)fv[qnext(na)];
            idx[p + 3] = (i32)fv[qprev(a)];
            idx[p + 4] = (i32)fv[qnext(nb)];
            idx[p + 5] = (i32)fv[qprev(bs)];
            /* numpy: 0.5 * alpha + 0.375 * (1.0 - alpha) and (1.0 - alpha) / 16.0 */
            double al = alpha[e];
            double x0 = 0.5 * al + 0.375 * (1.0 - al), x2 = (1.0 - al) / 16.0;
            dat[p] = x0;
            dat[p + 1] = x0;
            dat[p + 2] = x2;
            dat[p + 3] = x2;
            dat[p + 4] = x2;
            dat[p + 5] = x2;
        }
        i64 vb = base + 6 * (i64)E;
        for (Py_ssize_t v = 0; v < V; v++) {
            i64 r = vb + v_ptr[v];
            ip[F + E + v] = (i32)r;
            idx[r] = (i32)v;
            i64 o0 = off[v], k = off[v + 1] - o0;
            /* numpy: kf = max(k, 1); w_corner + 0.75 * w_crease + w_smooth * ((kf - 1.75)
             * / kf) and w_smooth / (kf * kf) */
            double kf = (double)(k > 1 ? k : 1);
            double c = wc[v];
            dat[r] = wco[v] + 0.75 * c + wsm[v] * ((kf - 1.75) / kf);
            double w = wsm[v] / (kf * kf);
            int up = use_p[v];
            for (i64 i = 0; i < k; i++) {
                i64 h = ring[o0 + i];
                i64 nr = qnext(h);
                i64 q = r + 1 + 2 * i;
                idx[q] = (i32)fv[nr];
                idx[q + 1] = (i32)fv[qnext(nr)];
                if (has_crease) {
                    i64 es = ce[h];
                    int cs = up ? p_sharp[es] : c_sharp[es];
                    dat[q] = 1.5 * w + (cs ? 0.125 : 0.0) * c;
                } else {
                    dat[q] = 1.5 * w;
                }
                dat[q + 1] = 0.25 * w;
            }
            if (is_b[v]) {
                i64 last = qprev(ring[off[v + 1] - 1]);
                int cs = 0;
                if (has_crease) {
                    i64 el = ce[last];
                    cs = up ? p_sharp[el] : c_sharp[el];
                }
                i64 q = vb + v_ptr[v + 1] - 1;
                idx[q] = (i32)fv[last];
                dat[q] = (cs ? 0.125 : 0.0) * c;
            }
        }
        ip[F + E + V] = (i32)(vb + v_ptr[V]);
        Py_END_ALLOW_THREADS
    }
    for (int i = 0; i < got; i++) PyBuffer_Release(&b[i]);
    Py_RETURN_NONE;
fail:
    for (int i = 0; i < got; i++) PyBuffer_Release(&b[i]);
    return NULL;
}

/*
 * csr_matmul3(indptr, indices, data, x, out, index_bytes): out[i, :] = sum_j data[j] *
 * x[indices[j], :] over row i, x and out (n, 3) float64 C-contiguous; the terms of each
 * row summed in storage order from 0.0 (scipy's csr_matvecs order: same rounding).
 */
static PyObject *csr_matmul3(PyObject *self, PyObject *args) {
    PyObject *o[5];
    int ib;
    if (!PyArg_ParseTuple(args, "OOOOOi", &o[0], &o[1], &o[2], &o[3], &o[4], &ib)) return NULL;
    if (ib != 4 && ib != 8) {
        PyErr_SetString(PyExc_ValueError, "cc_kernels: index_bytes must be 4 or 8");
        return NULL;
    }
    Py_buffer b[5];
    int got = 0;
    for (; got < 5; got++) {
        if (get_buf(o[got], &b[got], got == 4, 0, "argument") < 0) goto fail;
    }
    {
        Py_ssize_t rows = b[0].len / ib - 1;
        Py_ssize_t nnz = b[2].len / 8;
        Py_ssize_t nx = b[3].len / 24;
        if (rows < 0 || b[4].len < 24 * rows || b[1].len < ib * nnz) {
            PyErr_SetString(PyExc_ValueError, "cc_kernels: inconsistent CSR buffers");
            goto fail;
        }
        const double *d = b[2].buf, *x = b[3].buf;
        double *y = b[4].buf;
        int bad = 0;
        Py_BEGIN_ALLOW_THREADS
        if (ib == 4) {
            const i32 *ip = b[0].buf, *ix = b[1].buf;
            if (ip[rows] > nnz) bad = 1;
            for (Py_ssize_t i = 0; i < rows && !bad; i++) {
                double s0 = 0.0, s1 = 0.0, s2 = 0.0;
                for (i32 j = ip[i]; j < ip[i + 1]; j++) {
                    i32 c = ix[j];
                    if ((Py_ssize_t)(uint32_t)c >= nx) { bad = 1; break; }
                    double w = d[j];
                    const double *xc = x + 3 * (Py_ssize_t)c;
                    s0 += w * xc[0];
                    s1 += w * xc[1];
                    s2 += w * xc[2];
                }
                y[3 * i] = s0;
                y[3 * i + 1] = s1;
                y[3 * i + 2] = s2;
            }
        } else {
            const i64 *ip = b[0].buf, *ix = b[1].buf;
            if (ip[rows] > nnz) bad = 1;
            for (Py_ssize_t i = 0; i < rows && !bad; i++) {
                double s0 = 0.0, s1 = 0.0, s2 = 0.0;
                for (i64 j = ip[i]; j < ip[i + 1]; j++) {
                    i64 c = ix[j];
                    if (c < 0 || c >= nx) { bad = 1; break; }
                    double w = d[j];
                    const double *xc = x + 3 * c;
                    s0 += w * xc[0];
                    s1 += w * xc[1];
                    s2 += w * xc[2];
                }
                y[3 * i] = s0;
                y[3 * i + 1] = s1;
                y[3 * i + 2] = s2;
            }
        }
        Py_END_ALLOW_THREADS
        if (bad) {
            PyErr_SetString(PyExc_ValueError, "cc_kernels: column index out of range");
            goto fail;
        }
    }
    for (int i = 0; i < got; i++) PyBuffer_Release(&b[i]);
    Py_RETURN_NONE;
fail:
    for (int i = 0; i < got; i++) PyBuffer_Release(&b[i]);
    return NULL;
}

/*
 * quad_split_edges_closed(fv, corner_edge, edges, edge_corners, fine_corner_edge,
 *                         fine_edge_corners): corner_edge (H, 4) and edge_corners
 * (H + 2E, 2) of the quad split of a closed all-quad mesh, as quad_split.py's
 * _quad_group_c computes them (int64 in and out); an empty output is not written, and
 * edges are read only for the corner edges (pass an empty array otherwise).
 */
static PyObject *quad_split_edges_closed(PyObject *self, PyObject *args) {
    PyObject *o[6];
    if (!PyArg_ParseTuple(args, "OOOOOO", &o[0], &o[1], &o[2], &o[3], &o[4], &o[5]))
        return NULL;
    Py_buffer b[6];
    int got = 0;
    for (; got < 6; got++) {
        if (get_buf(o[got], &b[got], got >= 4, 0, "argument") < 0) goto fail;
    }
    {
        Py_ssize_t H = b[0].len / 8, E = b[3].len / 16;
        int want_ce = b[4].len > 0, want_ec = b[5].len > 0;  /* empty output: skipped */
        if (H % 4 || b[1].len != 8 * H || b[3].len != 16 * E || (want_ce && b[2].len != 16 * E) ||
            (want_ce && b[4].len != 32 * H) || (want_ec && b[5].len != 16 * (H + 2 * E))) {
            PyErr_SetString(PyExc_ValueError, "cc_kernels: inconsistent quad split buffers");
            goto fail;
        }
        const i64 *fv = b[0].buf, *ce = b[1].buf, *edges = b[2].buf, *ec = b[3].buf;
        i64 *fce = b[4].buf, *fec = b[5].buf;
        int bad = 0;
        Py_BEGIN_ALLOW_THREADS
        for (Py_ssize_t e = 0; e < E && !bad; e++)
            if (ec[2 * e] < 0 || ec[2 * e] >= H || ec[2 * e + 1] < 0 || ec[2 * e + 1] >= H)
                bad = 1;
        for (Py_ssize_t h = 0; h < H && !bad; h++)
            if (ce[h] < 0 || ce[h] >= E) bad = 1;
        for (Py_ssize_t f = 0; f < H / 4 && !bad; f++) {
            i64 h0 = 4 * (i64)f;
            /* order of the face's four corners by their (distinct) edge ids */
            i64 ord[4] = {0, 1, 2, 3};
            for (int i = 1; i < 4; i++)
                for (int j = i; j > 0 && ce[h0 + ord[j - 1]] > ce[h0 + ord[j]]; j--) {
                    i64 tmp = ord[j];
                    ord[j] = ord[j - 1];
                    ord[j - 1] = tmp;
                }
            i64 rank[4];
            for (int j = 0; j < 4; j++) {
                rank[ord[j]] = h0 + j;
                i64 hs = h0 + ord[j];
                if (want_ec) {
                    fec[2 * (h0 + j)] = 4 * qnext(hs) + 2;
                    fec[2 * (h0 + j) + 1] = 4 * hs + 1;
                }
            }
            for (int j = 0; j < 4 && want_ce; j++) {
                i64 h = h0 + j, hp = qprev(h);
                i64 e = ce[h], ep = ce[hp];
                i64 is_hi = fv[h] == edges[2 * e + 1];
                i64 is_hi_prev = fv[h] == edges[2 * ep + 1];
                fce[4 * h] = H + 2 * e + is_hi;
                fce[4 * h + 1] = rank[j];
                fce[4 * h + 2] = rank[(j + 3) & 3];
                fce[4 * h + 3] = H + 2 * ep + is_hi_prev;
            }
        }
        for (Py_ssize_t e = 0; e < E && !bad && want_ec; e++) {
            i64 a = ec[2 * e], bb = ec[2 * e + 1];
            i64 r = 2 * (H + 2 * (i64)e);
            fec[r] = 4 * qnext(bb) + 3;
            fec[r + 1] = 4 * a;
            fec[r + 2] = 4 * qnext(a) + 3;
            fec[r + 3] = 4 * bb;
        }
        Py_END_ALLOW_THREADS
        if (bad) {
            PyErr_SetString(PyExc_ValueError, "cc_kernels: not a closed mesh or index out of range");
            goto fail;
        }
    }
    for (int i = 0; i < got; i++) PyBuffer_Release(&b[i]);
    Py_RETURN_NONE;
fail:
    for (int i = 0; i < got; i++) PyBuffer_Release(&b[i]);
    return NULL;
}

static PyMethodDef methods[] = {
    {"quad_matrix_fill", quad_matrix_fill, METH_VARARGS,
     "Write the CSR arrays of the all-quad Catmull-Clark matrix (see catmull_clark.py)."},
    {"csr_matmul3", csr_matmul3, METH_VARARGS,
     "out = S @ x for CSR S and x of shape (n, 3), float64, scipy's summation order."},
    {"quad_split_edges_closed", quad_split_edges_closed, METH_VARARGS,
     "Corner edges and edge corners of the quad split of a closed all-quad mesh."},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef moddef = {
    PyModuleDef_HEAD_INIT, "cc_kernels",
    "Optional compiled loops of the Catmull-Clark rule (byte-identical to the numpy code).",
    -1, methods};

PyMODINIT_FUNC PyInit_cc_kernels(void) { return PyModule_Create(&moddef); }

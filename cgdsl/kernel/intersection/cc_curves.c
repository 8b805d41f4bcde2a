/*
 * cgdsl.kernel.intersection.cc_curves: optional compiled loops of curve/curve intersection.
 *
 * Role: the compiled twin of the numpy kernels in curve_kernels.py (leaf_seeds,
 * newton_pairs, project_points) on the Bezier pieces of two curves, handed in through the
 * buffer protocol. Every value is formed by the same IEEE double operations in the same
 * order as the numpy code (built with -ffp-contract=off: no fused multiply-add), and the
 * breadth-first subdivision keeps numpy's pair order, so both paths give byte-identical
 * results; the numpy code stays the reference and the fallback when this is not built.
 *
 * Must not: call back into Python, do I/O, or depend on numpy's C API (buffers only, so
 * the build needs no numpy headers). Allocates only its scratch memory and return values.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

typedef int64_t i64;

/* Bezier pieces of one curve: m pieces of np = p + 1 homogeneous points of D doubles. */
typedef struct {
    const double *ctrl, *lo, *hi;
    Py_ssize_t m;
    int np, D;
    double *work, *l1, *l2; /* scratch of eval_pc */
} pcs;

static int get_buf(PyObject *obj, Py_buffer *view, int writable, Py_ssize_t bytes,
                   const char *what) {
    int flags = PyBUF_C_CONTIGUOUS | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, view, flags) < 0) return -1;
    if (view->len != bytes) {
        PyErr_Format(PyExc_ValueError, "cc_curves: buffer %s has %zd bytes, expected %zd", what,
                     view->len, bytes);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

/* Open the three buffers of a pieces argument (views v[0..2]); 0 on success. */
static int open_pcs(PyObject *ctrl, PyObject *lo, PyObject *hi, int np, int D, pcs *P,
                    Py_buffer *v) {
    if (np < 2 || D < 2 || D > 4) {
        PyErr_SetString(PyExc_ValueError, "cc_curves: bad degree or dimension");
        return -1;
    }
    if (PyObject_GetBuffer(lo, &v[1], PyBUF_C_CONTIGUOUS) < 0) return -1;
    Py_ssize_t m = v[1].len / 8;
    if (m < 1 || v[1].len != 8 * m) {
        PyErr_SetString(PyExc_ValueError, "cc_curves: empty pieces");
        PyBuffer_Release(&v[1]);
        return -1;
    }
    if (get_buf(hi, &v[2], 0, 8 * m, "hi") < 0) {
        PyBuffer_Release(&v[1]);
        return -1;
    }
    if (get_buf(ctrl, &v[0], 0, 8 * m * np * D, "ctrl") < 0) {
        PyBuffer_Release(&v[1]);
        PyBuffer_Release(&v[2]);
        return -1;
    }
    P->ctrl = (const double *)v[0].buf;
    P->lo = (const double *)v[1].buf;
    P->hi = (const double *)v[2].buf;
    P->m = m;
    P->np = np;
    P->D = D;
    P->work = (double *)malloc(sizeof(double) * (size_t)(np + 5) * D);
    if (!P->work) {
        PyBuffer_Release(&v[0]);
        PyBuffer_Release(&v[1]);
        PyBuffer_Release(&v[2]);
        PyErr_NoMemory();
        return -1;
    }
    P->l1 = P->work + (size_t)np * D;
    P->l2 = P->l1 + 2 * D;
    return 0;
}

static void close_pcs(pcs *P, Py_buffer *v) {
    free(P->work);
    PyBuffer_Release(&v[0]);
    PyBuffer_Release(&v[1]);
    PyBuffer_Release(&v[2]);
}

/* Cartesian point c (and c1, c2 when order >= 1, 2) at x: eval_pieces of the numpy code. */
static void eval_pc(const pcs *P, double x, int order, double *c, double *c1, double *c2) {
    Py_ssize_t a = 0, b = P->m;
    while (a < b) { /* searchsorted(lo, x, side="right") */
        Py_ssize_t mid = (a + b) / 2;
        if (x < P->lo[mid]) b = mid;
        else a = mid + 1;
    }
    Py_ssize_t k = a - 1;
    if (k < 0) k = 0;
    if (k > P->m - 1) k = P->m - 1;
    const int D = P->D, p = P->np - 1, d = D - 1;
    double lo = P->lo[k];
    double dl = P->hi[k] - lo;
    double u = (x - lo) / dl;
    double v = 1.0 - u;
    double *w = P->work;
    memcpy(w, P->ctrl + (size_t)k * P->np * D, sizeof(double) * P->np * D);
    for (int cnt = P->np;; cnt--) {
        if (cnt == 3) memcpy(P->l2, w, sizeof(double) * 3 * D);
        if (cnt == 2) memcpy(P->l1, w, sizeof(double) * 2 * D);
        if (cnt == 1) break;
        for (int j = 0; j < cnt - 1; j++)
            for (int q = 0; q < D; q++) w[j * D + q] = v * w[j * D + q] + u * w[(j + 1) * D + q];
    }
    double wt = w[d];
    for (int q = 0; q < d; q++) c[q] = w[q] / wt;
    if (order < 1) return;
    double h1[4] = {0}, h2[4] = {0};
    const double *L1 = P->l1, *L2 = P->l2;
    for (int q = 0; q < D; q++) h1[q] = ((double)p * (L1[D + q] - L1[q])) / dl;
    double w1 = h1[d];
    for (int q = 0; q < d; q++) c1[q] = (h1[q] - w1 * c[q]) / wt;
    if (order < 2) return;
    for (int q = 0; q < D; q++)
        h2[q] = p >= 2 ? ((double)(p * (p - 1)) * ((L2[2 * D + q] - 2.0 * L2[D + q]) + L2[q])) /
                             (dl * dl)
                       : 0.0;
    double w2 = h2[d];
    for (int q = 0; q < d; q++) c2[q] = ((h2[q] - (2.0 * w1) * c1[q]) - w2 * c[q]) / wt;
}

static inline double clipd(double x, double lo, double hi) {
    return x < lo ? lo : (x > hi ? hi : x);
}

static inline double dotd(const double *a, const double *b, int d) {
    double r = a[0] * b[0];
    for (int q = 1; q < d; q++) r = r + a[q] * b[q];
    return r;
}

/* ------------------------------------------------------------------ leaf_seeds */

typedef struct {
    double *seg, *lo, *hi;
    i64 n;
} segs;

/* Boxes (min, max) of the Cartesian control points: (n, 2, d). */
static void seg_boxes(const segs *S, int np, int D, double *box) {
    const int d = D - 1;
    for (i64 i = 0; i < S->n; i++) {
        double *bl = box + (size_t)i * 2 * d, *bh = bl + d;
        const double *h = S->seg + (size_t)i * np * D;
        for (int r = 0; r < np; r++) {
            for (int q = 0; q < d; q++) {
                double x = h[r * D + q] / h[r * D + d];
                if (r == 0 || x < bl[q]) bl[q] = x;
                if (r == 0 || x > bh[q]) bh[q] = x;
            }
        }
    }
}

/* Halve the segments named in column `side` of pairs (numpy's _halve_paired). */
static int halve_paired(segs *S, int np, int D, i64 *pairs, i64 npairs, int side) {
    char *used = (char *)calloc((size_t)S->n, 1);
    i64 *inv = (i64 *)malloc(sizeof(i64) * (size_t)(S->n ? S->n : 1));
    if (!used || !inv) {
        free(used);
        free(inv);
        return -1;
    }
    for (i64 k = 0; k < npairs; k++) used[pairs[2 * k + side]] = 1;
    i64 U = 0;
    for (i64 i = 0; i < S->n; i++)
        if (used[i]) inv[i] = U++;
    size_t stride = (size_t)np * D;
    double *seg = (double *)malloc(sizeof(double) * stride * 2 * (size_t)(U ? U : 1));
    double *lo = (double *)malloc(sizeof(double) * 2 * (size_t)(U ? U : 1));
    double *hi = (double *)malloc(sizeof(double) * 2 * (size_t)(U ? U : 1));
    double *work = (double *)malloc(sizeof(double) * stride);
    if (!seg || !lo || !hi || !work) {
        free(used); free(inv); free(seg); free(lo); free(hi); free(work);
        return -1;
    }
    const int n = np - 1;
    for (i64 i = 0; i < S->n; i++) {
        if (!used[i]) continue;
        i64 r0 = inv[i];
        double *L = seg + (size_t)r0 * stride, *R = seg + (size_t)(U + r0) * stride;
        memcpy(work, S->seg + (size_t)i * stride, sizeof(double) * stride);
        memcpy(L, work, sizeof(double) * D);
        memcpy(R + (size_t)n * D, work + (size_t)n * D, sizeof(double) * D);
        for (int r = 1; r <= n; r++) {
            for (int j = 0; j <= n - r; j++)
                for (int q = 0; q < D; q++)
                    work[j * D + q] = 0.5 * (work[j * D + q] + work[(j + 1) * D + q]);
            memcpy(L + (size_t)r * D, work, sizeof(double) * D);
            memcpy(R + (size_t)(n - r) * D, work + (size_t)(n - r) * D, sizeof(double) * D);
        }
        double mid = 0.5 * (S->lo[i] + S->hi[i]);
        lo[r0] = S->lo[i];
        lo[U + r0] = mid;
        hi[r0] = mid;
        hi[U + r0] = S->hi[i];
    }
    for (i64 k = 0; k < npairs; k++) {
        i64 *a = pairs + 2 * k, *b = pairs + 2 * (npairs + k);
        b[0] = a[0];
        b[1] = a[1];
        a[side] = inv[a[side]];
        b[side] = a[side] + U;
    }
    free(used);
    free(inv);
    free(work);
    free(S->seg);
    free(S->lo);
    free(S->hi);
    S->seg = seg;
    S->lo = lo;
    S->hi = hi;
    S->n = 2 * U;
    return 0;
}

static int segs_copy(segs *S, const pcs *P) {
    size_t stride = (size_t)P->np * P->D;
    S->n = P->m;
    S->seg = (double *)malloc(sizeof(double) * stride * (size_t)P->m);
    S->lo = (double *)malloc(sizeof(double) * (size_t)P->m);
    S->hi = (double *)malloc(sizeof(double) * (size_t)P->m);
    if (!S->seg || !S->lo || !S->hi) return -1;
    memcpy(S->seg, P->ctrl, sizeof(double) * stride * (size_t)P->m);
    memcpy(S->lo, P->lo, sizeof(double) * (size_t)P->m);
    memcpy(S->hi, P->hi, sizeof(double) * (size_t)P->m);
    return 0;
}

/* Closest points of the chords of one leaf pair (numpy's _chord_seeds); 1 if kept. */
static int chord_seed(const segs *S1, const segs *S2, int np1, int np2, int D, i64 i, i64 j,
                      double keep, double *s_out, double *t_out) {
    const int d = D - 1;
    double a1[3] = {0}, b1[3] = {0}, a2[3] = {0}, b2[3] = {0}, d1[3] = {0}, d2[3] = {0}, r[3] = {0};
    const double *h1 = S1->seg + (size_t)i * np1 * D, *h2 = S2->seg + (size_t)j * np2 * D;
    const double *e1 = h1 + (size_t)(np1 - 1) * D, *e2 = h2 + (size_t)(np2 - 1) * D;
    for (int q = 0; q < d; q++) {
        a1[q] = h1[q] / h1[d];
        b1[q] = e1[q] / e1[d];
        a2[q] = h2[q] / h2[d];
        b2[q] = e2[q] / e2[d];
    }
    for (int q = 0; q < d; q++) {
        d1[q] = b1[q] - a1[q];
        d2[q] = b2[q] - a2[q];
        r[q] = a1[q] - a2[q];
    }
    double aa = dotd(d1, d1, d), ee = dotd(d2, d2, d), ff = dotd(d2, r, d);
    double cc = dotd(d1, r, d), bb = dotd(d1, d2, d);
    double den = aa * ee - bb * bb;
    double s = clipd(den > 1e-300 ? (bb * ff - cc * ee) / den : 0.0, 0.0, 1.0);
    double t = ee > 0 ? (bb * s + ff) / ee : 0.0;
    double tc = clipd(t, 0.0, 1.0);
    if (t != tc) s = clipd(aa > 0 ? (bb * tc - cc) / aa : 0.0, 0.0, 1.0);
    t = tc;
    double g[3] = {0};
    for (int q = 0; q < d; q++) g[q] = ((a1[q] + s * d1[q]) - a2[q]) - t * d2[q];
    double dist = sqrt(dotd(g, g, d));
    if (!(dist <= keep)) return 0;
    *s_out = S1->lo[i] + s * (S1->hi[i] - S1->lo[i]);
    *t_out = S2->lo[j] + t * (S2->hi[j] - S2->lo[j]);
    return 1;
}

/*
 * leaf_seeds(ctrl1, lo1, hi1, ctrl2, lo2, hi2, np1, np2, D, r1, r2, pad, keep, max_pairs)
 * -> (status, level, s_bytes, t_bytes); status 0 ok, 1 budget exceeded at `level`,
 * 2 out of memory. s_bytes/t_bytes hold float64 seeds in numpy's order.
 */
static PyObject *leaf_seeds(PyObject *self, PyObject *args) {
    PyObject *o[6];
    int np1, np2, D, r1, r2;
    double pad, keep;
    long long max_pairs;
    if (!PyArg_ParseTuple(args, "OOOOOOiiiiiddL", &o[0], &o[1], &o[2], &o[3], &o[4], &o[5],
                          &np1, &np2, &D, &r1, &r2, &pad, &keep, &max_pairs))
        return NULL;
    Py_buffer v1[3], v2[3];
    pcs P1, P2;
    if (open_pcs(o[0], o[1], o[2], np1, D, &P1, v1) < 0) return NULL;
    if (open_pcs(o[3], o[4], o[5], np2, D, &P2, v2) < 0) {
        close_pcs(&P1, v1);
        return NULL;
    }
    const int d = D - 1;
    int status = 0, level = 0;
    segs S1 = {0}, S2 = {0};
    i64 *pairs = NULL;
    double *box1 = NULL, *box2 = NULL, *so = NULL, *to = NULL;
    i64 nout = 0;
    if (segs_copy(&S1, &P1) < 0 || segs_copy(&S2, &P2) < 0) goto oom;
    i64 npairs = S1.n * S2.n, cap = npairs;
    pairs = (i64 *)malloc(sizeof(i64) * 2 * (size_t)cap);
    if (!pairs) goto oom;
    for (i64 i = 0; i < S1.n; i++)
        for (i64 j = 0; j < S2.n; j++) {
            pairs[2 * (i * S2.n + j)] = i;
            pairs[2 * (i * S2.n + j) + 1] = j;
        }
    int level1 = 0, level2 = 0;
    for (;;) {
        free(box1);
        free(box2);
        box1 = (double *)malloc(sizeof(double) * 2 * d * (size_t)(S1.n ? S1.n : 1));
        box2 = (double *)malloc(sizeof(double) * 2 * d * (size_t)(S2.n ? S2.n : 1));
        if (!box1 || !box2) goto oom;
        seg_boxes(&S1, np1, D, box1);
        seg_boxes(&S2, np2, D, box2);
        i64 kept = 0;
        for (i64 k = 0; k < npairs; k++) {
            i64 i = pairs[2 * k], j = pairs[2 * k + 1];
            const double *bl1 = box1 + (size_t)i * 2 * d, *bh1 = bl1 + d;
            const double *bl2 = box2 + (size_t)j * 2 * d, *bh2 = bl2 + d;
            int hit = 1;
            for (int q = 0; q < d; q++)
                if (!((bl1[q] <= bh2[q] + pad) && (bl2[q] <= bh1[q] + pad))) hit = 0;
            if (hit) {
                pairs[2 * kept] = i;
                pairs[2 * kept + 1] = j;
                kept++;
            }
        }
        npairs = kept;
        int split1 = level1 < r1, split2 = level2 < r2;
        if (!(split1 || split2) || npairs == 0) break;
        if (npairs * (split1 ? 2 : 1) * (split2 ? 2 : 1) > (i64)max_pairs) {
            status = 1;
            level = level1 > level2 ? level1 : level2;
            goto done;
        }
        i64 need = npairs * (split1 ? 2 : 1) * (split2 ? 2 : 1);
        if (need > cap) {
            i64 *np_ = (i64 *)realloc(pairs, sizeof(i64) * 2 * (size_t)need);
            if (!np_) goto oom;
            pairs = np_;
            cap = need;
        }
        if (split1) {
            if (halve_paired(&S1, np1, D, pairs, npairs, 0) < 0) goto oom;
            npairs *= 2;
            level1++;
        }
        if (split2) {
            if (halve_paired(&S2, np2, D, pairs, npairs, 1) < 0) goto oom;
            npairs *= 2;
            level2++;
        }
    }
    so = (double *)malloc(sizeof(double) * (size_t)(npairs ? npairs : 1));
    to = (double *)malloc(sizeof(double) * (size_t)(npairs ? npairs : 1));
    if (!so || !to) goto oom;
    for (i64 k = 0; k < npairs; k++)
        nout += chord_seed(&S1, &S2, np1, np2, D, pairs[2 * k], pairs[2 * k + 1], keep,
                           so + nout, to + nout);
    goto done;
oom:
    status = 2;
done:;
    PyObject *res = NULL;
    if (status == 0)
        res = Py_BuildValue("iiy#y#", 0, 0, (const char *)so, (Py_ssize_t)(8 * nout),
                            (const char *)to, (Py_ssize_t)(8 * nout));
    else
        res = Py_BuildValue("iiy#y#", status, level, "", (Py_ssize_t)0, "", (Py_ssize_t)0);
    free(S1.seg); free(S1.lo); free(S1.hi);
    free(S2.seg); free(S2.lo); free(S2.hi);
    free(pairs); free(box1); free(box2); free(so); free(to);
    close_pcs(&P1, v1);
    close_pcs(&P2, v2);
    return res;
}

/* ------------------------------------------------------------------ newton_pairs */

/*
 * newton_pairs(ctrl1, lo1, hi1, ctrl2, lo2, hi2, np1, np2, D, s, t, out, floor, width,
 * iters): s, t (n,) updated in place; out (n, 3 d + 1) = midpoint, distance, c1', c2'.
 */
static PyObject *newton_pairs(PyObject *self, PyObject *args) {
    PyObject *o[9];
    int np1, np2, D, iters;
    double floor_, width;
    if (!PyArg_ParseTuple(args, "OOOOOOiiiOOOddi", &o[0], &o[1], &o[2], &o[3], &o[4], &o[5],
                          &np1, &np2, &D, &o[6], &o[7], &o[8], &floor_, &width, &iters))
        return NULL;
    Py_buffer v1[3], v2[3], bs, bt, bo;
    pcs P1, P2;
    if (open_pcs(o[0], o[1], o[2], np1, D, &P1, v1) < 0) return NULL;
    if (open_pcs(o[3], o[4], o[5], np2, D, &P2, v2) < 0) {
        close_pcs(&P1, v1);
        return NULL;
    }
    const int d = D - 1;
    if (PyObject_GetBuffer(o[6], &bs, PyBUF_C_CONTIGUOUS | PyBUF_WRITABLE) < 0) goto fail0;
    Py_ssize_t n = bs.len / 8;
    if (get_buf(o[7], &bt, 1, 8 * n, "t") < 0) goto fail1;
    if (get_buf(o[8], &bo, 1, 8 * n * (3 * d + 1), "out") < 0) goto fail2;
    double *S = (double *)bs.buf, *T = (double *)bt.buf, *out = (double *)bo.buf;
    double a1 = P1.lo[0], b1 = P1.hi[P1.m - 1], a2 = P2.lo[0], b2 = P2.hi[P2.m - 1];
    for (Py_ssize_t k = 0; k < n; k++) {
        double s = S[k], t = T[k], p1[3] = {0}, d1[3] = {0}, p2[3] = {0}, d2[3] = {0}, f[3] = {0};
        double q1[3] = {0}, e1[3] = {0}, q2[3] = {0}, e2[3] = {0}, fn[3] = {0};
        eval_pc(&P1, s, 1, p1, d1, NULL);
        eval_pc(&P2, t, 1, p2, d2, NULL);
        for (int q = 0; q < d; q++) f[q] = p1[q] - p2[q];
        double err = sqrt(dotd(f, f, d)), lam = 1e-9;
        for (int it = 0; it < iters; it++) {
            if (!(err > floor_)) break;
            double a11 = dotd(d1, d1, d), a12 = dotd(d1, d2, d), a22 = dotd(d2, d2, d);
            double g1 = dotd(d1, f, d), g2 = dotd(d2, f, d);
            double scale = a11 + a22;
            scale = scale > 1e-300 ? scale : 1e-300;
            double mu = lam * scale;
            double m11 = a11 + mu, m22 = a22 + mu;
            double det = m11 * m22 - a12 * a12;
            double ds = (a12 * g2 - g1 * m22) / det;
            double dt = (m11 * g2 - a12 * g1) / det;
            double sn = clipd(s + ds, a1, b1), tn = clipd(t + dt, a2, b2);
            if (!((det > 0) && ((fabs(sn - s) > width) || (fabs(tn - t) > width)))) break;
            eval_pc(&P1, sn, 1, q1, e1, NULL);
            eval_pc(&P2, tn, 1, q2, e2, NULL);
            for (int q = 0; q < d; q++) fn[q] = q1[q] - q2[q];
            double en = sqrt(dotd(fn, fn, d));
            int better = en <= err;
            if (better) {
                s = sn;
                t = tn;
                for (int q = 0; q < d; q++) {
                    p1[q] = q1[q];
                    d1[q] = e1[q];
                    d2[q] = e2[q];
                    f[q] = fn[q];
                }
                err = en;
            }
            lam = clipd(better ? lam * 0.3 : lam * 10.0, 1e-12, 1e6);
        }
        S[k] = s;
        T[k] = t;
        double *row = out + (size_t)k * (3 * d + 1);
        for (int q = 0; q < d; q++) {
            row[q] = p1[q] - 0.5 * f[q];
            row[d + 1 + q] = d1[q];
            row[2 * d + 1 + q] = d2[q];
        }
        row[d] = err;
    }
    PyBuffer_Release(&bo);
    PyBuffer_Release(&bt);
    PyBuffer_Release(&bs);
    close_pcs(&P1, v1);
    close_pcs(&P2, v2);
    Py_RETURN_NONE;
fail2:
    PyBuffer_Release(&bt);
fail1:
    PyBuffer_Release(&bs);
fail0:
    close_pcs(&P1, v1);
    close_pcs(&P2, v2);
    return NULL;
}

/* ------------------------------------------------------------------ project_points */

/*
 * project_points(ctrl1, lo1, hi1, ctrl2, lo2, hi2, np1, np2, D, s, t, dist, width, iters):
 * t (n,) updated in place (the projection of c1(s) onto curve 2), dist (n,) written.
 */
static PyObject *project_points(PyObject *self, PyObject *args) {
    PyObject *o[9];
    int np1, np2, D, iters;
    double width;
    if (!PyArg_ParseTuple(args, "OOOOOOiiiOOOdi", &o[0], &o[1], &o[2], &o[3], &o[4], &o[5],
                          &np1, &np2, &D, &o[6], &o[7], &o[8], &width, &iters))
        return NULL;
    Py_buffer v1[3], v2[3], bs, bt, bd;
    pcs P1, P2;
    if (open_pcs(o[0], o[1], o[2], np1, D, &P1, v1) < 0) return NULL;
    if (open_pcs(o[3], o[4], o[5], np2, D, &P2, v2) < 0) {
        close_pcs(&P1, v1);
        return NULL;
    }
    const int d = D - 1;
    if (PyObject_GetBuffer(o[6], &bs, PyBUF_C_CONTIGUOUS) < 0) goto fail0;
    Py_ssize_t n = bs.len / 8;
    if (get_buf(o[7], &bt, 1, 8 * n, "t") < 0) goto fail1;
    if (get_buf(o[8], &bd, 1, 8 * n, "dist") < 0) goto fail2;
    const double *S = (const double *)bs.buf;
    double *T = (double *)bt.buf, *dist = (double *)bd.buf;
    double a = P2.lo[0], b = P2.hi[P2.m - 1];
    for (Py_ssize_t k = 0; k < n; k++) {
        double p[3] = {0}, q[3] = {0}, dq[3] = {0}, ddq[3] = {0}, r[3] = {0}, t = T[k];
        eval_pc(&P1, S[k], 0, p, NULL, NULL);
        for (int it = 0; it < iters; it++) {
            eval_pc(&P2, t, 2, q, dq, ddq);
            for (int c = 0; c < d; c++) r[c] = q[c] - p[c];
            double g = dotd(r, dq, d);
            double h = dotd(dq, dq, d) + dotd(r, ddq, d);
            h = fabs(h) > 1e-300 ? h : 1e-300;
            h = h > 0 ? h : fabs(h) + 1e-12;
            double tn = clipd(t - g / h, a, b);
            int settled = fabs(tn - t) <= width;
            t = tn;
            if (settled) break;
        }
        eval_pc(&P2, t, 0, q, NULL, NULL);
        for (int c = 0; c < d; c++) r[c] = q[c] - p[c];
        T[k] = t;
        dist[k] = sqrt(dotd(r, r, d));
    }
    PyBuffer_Release(&bd);
    PyBuffer_Release(&bt);
    PyBuffer_Release(&bs);
    close_pcs(&P1, v1);
    close_pcs(&P2, v2);
    Py_RETURN_NONE;
fail2:
    PyBuffer_Release(&bt);
fail1:
    PyBuffer_Release(&bs);
fail0:
    close_pcs(&P1, v1);
    close_pcs(&P2, v2);
    return NULL;
}

static PyMethodDef methods[] = {
    {"leaf_seeds", leaf_seeds, METH_VARARGS, "Breadth-first subdivision seeds (11.6.1)."},
    {"newton_pairs", newton_pairs, METH_VARARGS, "Damped Gauss-Newton per pair."},
    {"project_points", project_points, METH_VARARGS, "Newton projection onto curve 2."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "cc_curves",
    "Optional compiled loops of curve/curve intersection (same bytes as curve_kernels).", -1,
    methods,
};

PyMODINIT_FUNC PyInit_cc_curves(void) { return PyModule_Create(&module); }

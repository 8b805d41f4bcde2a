"""Knot vectors of the exact patches: uniform, clamped, graded; Boehm insertion; basis values.

Uniform (unclamped) B-splines, as subdivision gives them, are converted to clamped form
by knot insertion (what CAD exchange formats expect). Pure numpy/scipy.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from scipy.interpolate import BSpline

from cgdsl.errors import GeometryError, ParameterError

if TYPE_CHECKING:
    pass


__all__ = [
    "insert_knot",
    "clamp_uniform",
    "clamp_knots",
    "uniform_knots",
    "graded_knots",
]


def uniform_knots(n_poles: int, degree: int) -> np.ndarray:
    """Flat uniform (unclamped) knots ``k - degree``: domain [0, n_poles - degree]."""
    return np.arange(n_poles + degree + 1, dtype=float) - degree


def insert_knot(knots: np.ndarray, poles: np.ndarray, degree: int, t: float):
    """Boehm's knot insertion of ``t`` once, along axis 0 of ``poles``.

    Returns (new_knots, new_poles); the curve (or each column of a net) is unchanged.
    """
    p = degree
    n = len(knots) - p - 1
    if not (knots[p] <= t <= knots[n]):
        raise ParameterError(f"knot {t} outside the domain [{knots[p]}, {knots[n]}]")
    # Span k with knots[k] <= t <= knots[k+1]; at t == knots[k+1] both neighbouring spans
    # give the same poles, so clipping to the last span is safe.
    k = int(np.clip(np.searchsorted(knots, t, side="right") - 1, p, n - 1))
    i = np.arange(k - p + 1, k + 1)
    denom = knots[i + p] - knots[i]
    alpha = np.where(denom > 0, (t - knots[i]) / np.where(denom > 0, denom, 1.0), 0.0)
    shape = (-1,) + (1,) * (poles.ndim - 1)
    alpha = alpha.reshape(shape)
    mid = (1 - alpha) * poles[i - 1] + alpha * poles[i]
    new_poles = np.concatenate([poles[: k - p + 1], mid, poles[k:]], axis=0)
    new_knots = np.concatenate([knots[: k + 1], [t], knots[k + 1 :]])
    return new_knots, new_poles


def clamp_uniform(poles: np.ndarray, degree: int, axis: int = 0):
    """Clamp a uniform B-spline (knots ``uniform_knots``) along ``axis``.

    Inserts the domain ends until they have multiplicity ``degree`` and drops the poles
    that no longer influence the domain. Returns (clamped flat knots, poles), the knots
    spanning [0, n - degree] with end multiplicity degree + 1.
    """
    P = np.moveaxis(np.asarray(poles, dtype=float), axis, 0)
    n = P.shape[0]
    p = degree
    if n <= p:
        raise ParameterError(f"a degree-{p} B-spline needs more than {p} poles, got {n}")
    T = uniform_knots(n, p)
    lo, hi = 0.0, float(n - p)
    for _ in range(p - 1):
        T, P = insert_knot(T, P, p, lo)
    for _ in range(p - 1):
        T, P = insert_knot(T, P, p, hi)
    # Now lo and hi have multiplicity p: the first and last p - 1 poles lie outside.
    P = P[p - 1 : P.shape[0] - (p - 1)]
    T = T[p - 1 : len(T) - (p - 1)]
    T = T.copy()
    T[0] = lo
    T[-1] = hi
    return T, np.moveaxis(P, 0, axis)


def clamp_knots(knots: np.ndarray, poles: np.ndarray, degree: int, axis: int = 0):
    """Clamp any B-spline along ``axis``: domain ends to multiplicity ``degree`` + 1.

    Knot insertion at the domain ends (knots[p] and knots[n]) until each has
    multiplicity ``degree``, then the poles and knots outside the domain are dropped.
    The surface/curve over the domain is unchanged.
    """
    P = np.moveaxis(np.asarray(poles, dtype=float), axis, 0)
    T = np.asarray(knots, dtype=float).copy()
    p = degree
    n = P.shape[0]
    if len(T) != n + p + 1:
        raise ParameterError(f"{n} poles of degree {p} need {n + p + 1} knots, got {len(T)}")
    lo, hi = float(T[p]), float(T[n])
    if not hi > lo:
        raise GeometryError("B-spline with an empty parameter domain (all knot intervals 0)")
    while int(np.sum(T == lo)) < p:
        T, P = insert_knot(T, P, p, lo)
    while int(np.sum(T == hi)) < p:
        T, P = insert_knot(T, P, p, hi)
    j = int(np.flatnonzero(T == lo)[-1])  # first span of the domain is [T[j], T[j+1]]
    P = P[j - p :]
    T = T[j - p :].copy()
    j2 = int(np.flatnonzero(T == hi)[0])  # last span is [T[j2-1], T[j2]]
    P = P[:j2]
    T = T[: j2 + p + 1].copy()
    T[: p + 1] = lo
    T[-p - 1 :] = hi
    return T, np.moveaxis(P, 0, axis)


def bspline_basis(knots: np.ndarray, degree: int, x: np.ndarray, nu: int = 0) -> np.ndarray:
    """Dense B-spline basis (len(x), n) (or its nu-th derivative) at x."""
    n = len(knots) - degree - 1
    return BSpline(knots, np.eye(n), degree, extrapolate=False)(x, nu)


def graded_knots(segments: int, grading: float = 2.0) -> np.ndarray:
    """Clamped cubic knots on [0, 1], symmetric, denser towards both ends.

    Near an extraordinary vertex the limit surface, as a function of the Catmull-Clark
    parameter, behaves like r^(log2(1/lambda)) (lambda the subdominant eigenvalue), which
    a polynomial matches badly; grading the knots like x^grading near the ends makes
    the cells there small. Symmetric, so neighbouring patches sharing an edge (in either
    direction) have the same knots and their boundary curves can be identical.
    """
    s = np.linspace(0.0, 1.0, segments + 1)
    g = np.where(s <= 0.5, 0.5 * (2 * s) ** grading, 1 - 0.5 * (2 * (1 - s)) ** grading)
    g[0], g[-1] = 0.0, 1.0
    return np.concatenate([[0.0] * 3, g, [1.0] * 3])

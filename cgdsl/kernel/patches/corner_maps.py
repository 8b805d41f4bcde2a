"""Parameter maps that take the singular speed out of fitted faces at extraordinary corners.

Near an extraordinary vertex of valence n the Catmull-Clark limit, as a function of the
dyadic parameter s of a face, moves like ``|p - v| ~ s^alpha``, ``alpha = log2(1 /
lambda_n)`` (lambda_n the subdominant eigenvalue): each level halves s and scales the
ring by lambda_n. For n = 5 (alpha = 0.86) the speed is infinite at the vertex, for n = 3
(1.29) it vanishes; a polynomial in s follows neither well, so a fitted bicubic's error
in the span at the corner falls only like h^alpha (measured on a pentagonal prism: 1.8-fold
per doubling of the spans). Relabelling the samples with ``s' = s^alpha`` near that
corner makes the limit about linear in s' along the edges (used where alpha < 1; see
:func:`corner_exponents`).

:func:`side_map` is that relabelling for one side, from the exponents at its two ends
(blended by a smooth step; ``side_map(1 - s, b, a) = 1 - side_map(s, a, b)``, so the two
faces on an edge, which may run it in opposite directions, give the same labels and keep
sharing one boundary curve). :func:`face_map` extends the four side maps of a face to
its square (bilinear blend of opposite sides, Coons style): every side maps onto itself
with its own side map. The fitted patch is then a patch in the relabelled parameters; a
reparametrisation changes no geometry.

Pure numpy.
"""

from __future__ import annotations

import numpy as np

__all__ = ["corner_exponents", "side_map", "face_map"]


def corner_exponents(valence: np.ndarray, smooth: np.ndarray, subdominant) -> np.ndarray:
    """(V,) alpha per vertex: ``log2(1 / lambda(valence))`` where ``smooth`` (interior,
    untagged), else 1 (no relabelling). ``subdominant(n)`` gives lambda_n."""
    n = np.asarray(valence, dtype=float)
    a = np.ones(len(n))
    m = np.asarray(smooth, dtype=bool) & (n >= 3)
    a[m] = np.log2(1.0 / np.asarray(subdominant(n[m]), dtype=float))
    # Only infinite speeds (alpha < 1: valence >= 5) are relabelled: at valence 3
    # (alpha 1.29) s^alpha squeezes the samples into the corner span and the fit there
    # got worse (pentagonal prism: 7.1e-4 against 5.5e-4 without, 16 spans, 5 levels).
    a = np.minimum(a, 1.0)
    a[np.abs(a - 1.0) < 1e-12] = 1.0
    return a


def _step(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return s * s * (3.0 - 2.0 * s), 6.0 * s * (1.0 - s)


def side_map(s: np.ndarray, a: float, b: float) -> tuple[np.ndarray, np.ndarray]:
    """(labels, d labels / ds) on [0, 1]: ``s^a`` at 0, ``1 - (1 - s)^b`` at 1."""
    s = np.clip(np.asarray(s, dtype=float), 0.0, 1.0)
    if a == 1.0 and b == 1.0:
        return s.copy(), np.ones_like(s)
    w, dw = _step(s)
    g0 = s**a
    g1 = 1.0 - (1.0 - s) ** b
    with np.errstate(divide="ignore", invalid="ignore"):
        d0 = np.where(s > 0, a * s ** (a - 1.0), 0.0 if a > 1 else np.inf)
        d1 = np.where(s < 1, b * (1.0 - s) ** (b - 1.0), 0.0 if b > 1 else np.inf)
    g = (1.0 - w) * g0 + w * g1
    g[s == 0.0], g[s == 1.0] = 0.0, 1.0
    with np.errstate(invalid="ignore"):
        dg = (1.0 - w) * d0 + w * d1 + dw * (g1 - g0)
    return g, dg


def face_map(alpha4: np.ndarray, U: np.ndarray, V: np.ndarray):
    """Relabelled (U', V') and the Jacobian d(U', V') / d(U, V) as (k, 2, 2) for a face
    whose corners 0..3 ((0,0), (1,0), (1,1), (0,1)) have exponents ``alpha4``."""
    a0, a1, a2, a3 = (float(x) for x in alpha4)
    gb, gbd = side_map(U, a0, a1)  # v = 0: corner 0 -> 1
    gt, gtd = side_map(U, a3, a2)  # v = 1: corner 3 -> 2
    hl, hld = side_map(V, a0, a3)  # u = 0: corner 0 -> 3
    hr, hrd = side_map(V, a1, a2)  # u = 1: corner 1 -> 2
    u = np.clip(U, 0.0, 1.0)
    v = np.clip(V, 0.0, 1.0)
    Up = (1.0 - v) * gb + v * gt
    Vp = (1.0 - u) * hl + u * hr
    J = np.empty((len(u), 2, 2))
    J[:, 0, 0] = _wmul(1.0 - v, gbd) + _wmul(v, gtd)
    J[:, 0, 1] = gt - gb
    J[:, 1, 0] = hr - hl
    J[:, 1, 1] = _wmul(1.0 - u, hld) + _wmul(u, hrd)
    return Up, Vp, J


def _wmul(w: np.ndarray, d: np.ndarray) -> np.ndarray:
    """w * d with 0 * inf = 0 (an infinite side speed weighted by zero)."""
    with np.errstate(invalid="ignore"):
        return np.where(w == 0.0, 0.0, w * d)


def is_identity(alpha4: np.ndarray) -> bool:
    """True when no corner of the face is relabelled."""
    return bool(np.all(np.asarray(alpha4) == 1.0))

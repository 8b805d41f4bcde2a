"""Exact B-spline patches of subdivision limits (cgdsl.kernel.patches.exact).

Independent facts only: the Catmull-Clark limit-position formula (18.6.12) written here
from the text, the cubic B-spline limit of boundary/crease curves, scipy's B-spline
evaluator and OCCT's Geom_BSplineSurface for the patches, and the subdivision engineer's
refinement (a different code path) for dense limit samples.
"""

from __future__ import annotations

import numpy as np
import pytest
import subd_meshes
from scipy.interpolate import BSpline

from cgdsl.errors import GeometryError, ParameterError
from cgdsl.kernel.patches.doo_sabin import doo_sabin_patches
from cgdsl.kernel.patches.exact import catmull_clark_patches
from cgdsl.kernel.patches.fitting import catmull_clark_limit_patches
from cgdsl.kernel.patches.knots import clamp_uniform, insert_knot, uniform_knots
from cgdsl.kernel.subdivision.topology import topology_from_faces


def torus_cage(nu=16, nv=8, R=3.0, r=1.0, noise=0.0, seed=0):
    """subd_meshes.torus_cage, its points moved by normal noise of scale ``noise``."""
    P, faces = subd_meshes.torus_cage(nu, nv, R, r)
    return P + np.random.default_rng(seed).normal(scale=noise, size=P.shape), faces


def grid_cage(nx=6, ny=5, seed=1):
    """An open quad grid with random heights; vertex (i, j) = i * (ny + 1) + j."""
    rng = np.random.default_rng(seed)
    P = np.array(
        [[i, j, rng.normal(scale=0.3)] for i in range(nx + 1) for j in range(ny + 1)], float
    )
    faces = [
        [i * (ny + 1) + j, (i + 1) * (ny + 1) + j, (i + 1) * (ny + 1) + j + 1, i * (ny + 1) + j + 1]
        for i in range(nx)
        for j in range(ny)
    ]
    return P, faces


def cc_limit_formula(P, faces):
    """(18.6.12) at every vertex of a closed quad mesh, written independently (loops)."""
    nbrs = {v: set() for v in range(len(P))}
    diag = {v: [] for v in range(len(P))}
    for f in faces:
        for k in range(4):
            v = f[k]
            nbrs[v].add(f[(k + 1) % 4])
            nbrs[v].add(f[(k - 1) % 4])
            diag[v].append(f[(k + 2) % 4])
    out = np.empty_like(P)
    for v in range(len(P)):
        n = len(nbrs[v])
        e = sum(P[w] for w in nbrs[v])
        fs = sum(P[w] for w in diag[v])
        out[v] = (n * n * P[v] + 4 * e + fs) / (n * (n + 5))
    return out


def occ_surface(patch):
    from OCP.Geom import Geom_BSplineSurface
    from OCP.gp import gp_Pnt
    from OCP.TColgp import TColgp_Array2OfPnt
    from OCP.TColStd import TColStd_Array1OfInteger, TColStd_Array1OfReal

    nu, nv, _ = patch.poles.shape
    arr = TColgp_Array2OfPnt(1, nu, 1, nv)
    for i in range(nu):
        for j in range(nv):
            arr.SetValue(i + 1, j + 1, gp_Pnt(*map(float, patch.poles[i, j])))

    def km(T):
        u, m = np.unique(T, return_counts=True)
        a, b = TColStd_Array1OfReal(1, len(u)), TColStd_Array1OfInteger(1, len(u))
        for i, (x, y) in enumerate(zip(u, m)):
            a.SetValue(i + 1, float(x))
            b.SetValue(i + 1, int(y))
        return a, b

    ku, mu = km(patch.knots_u)
    kv, mv = km(patch.knots_v)
    return Geom_BSplineSurface(arr, ku, kv, mu, mv, *patch.degree)


def occ_distance(surfaces, points):
    """Distance from each point to the nearest of the OCCT surfaces."""
    from OCP.GeomAPI import GeomAPI_ProjectPointOnSurf
    from OCP.gp import gp_Pnt

    out = []
    for p in points:
        best = np.inf
        for s in surfaces:
            proj = GeomAPI_ProjectPointOnSurf(gp_Pnt(*map(float, p)), s)
            if proj.NbPoints():
                best = min(best, proj.LowerDistance())
        out.append(best)
    return np.array(out)


# --------------------------------------------------------------------------------------


def test_insert_knot_and_clamp_keep_the_curve():
    rng = np.random.default_rng(3)
    Q = rng.normal(size=(8, 3))
    T = uniform_knots(8, 3)
    x = np.linspace(0, 5, 41)
    ref = BSpline(T, Q, 3)(x)
    T2, Q2 = insert_knot(T, Q, 3, 1.7)
    assert len(T2) == len(T) + 1 and len(Q2) == 9
    assert np.abs(BSpline(T2, Q2, 3)(x) - ref).max() < 1e-13
    for p in (2, 3):
        Tc, Qc = clamp_uniform(Q, p)
        xs = np.linspace(0, 8 - p, 33)
        assert np.abs(BSpline(Tc, Qc, p)(xs) - BSpline(uniform_knots(8, p), Q, p)(xs)).max() < 1e-13
        # Clamped: end multiplicity p + 1, and the curve interpolates its end poles.
        assert (Tc[: p + 1] == 0).all() and (Tc[-p - 1 :] == 8 - p).all()
    with pytest.raises(ParameterError):
        insert_knot(T, Q, 3, 99.0)


def test_torus_patches_are_packed_and_hold_the_limit_points():
    P, faces = torus_cage(noise=0.08)
    t = topology_from_faces(faces=faces)
    lay = catmull_clark_patches(t, P)
    assert len(lay.irregular_faces) == 0
    assert len(lay.patches) == 4  # 16 x 8 faces in four 8 x 4 blocks
    assert sorted(p.faces.size for p in lay.patches) == [32] * 4
    limits = cc_limit_formula(P, faces)
    surfaces = [occ_surface(p) for p in lay.patches]
    assert occ_distance(surfaces, limits).max() < 1e-9
    # The packed patch's corners of each face are those limit points (by parameter).
    for p in lay.patches:
        W, H = p.faces.shape
        a, b = np.meshgrid(np.arange(W + 1), np.arange(H + 1), indexing="ij")
        pts = p.evaluate(a.ravel().astype(float), b.ravel().astype(float))
        d = np.linalg.norm(pts[:, None] - limits[None], axis=2).min(axis=1)
        assert d.max() < 1e-12


def test_occt_and_kernel_evaluation_agree_inside_patches():
    P, faces = torus_cage(noise=0.1, seed=4)
    lay = catmull_clark_patches(topology_from_faces(faces=faces), P)
    p = lay.patches[0]
    s = occ_surface(p)
    rng = np.random.default_rng(0)
    (u0, u1), (v0, v1) = p.domain
    u, v = rng.uniform(u0, u1, 30), rng.uniform(v0, v1, 30)
    mine = p.evaluate(u, v)
    occ = np.array(
        [[s.Value(a, b).X(), s.Value(a, b).Y(), s.Value(a, b).Z()] for a, b in zip(u, v)]
    )
    assert np.abs(mine - occ).max() < 1e-12


def _boundary_limit(P, chain):
    """Cubic B-spline limit (a + 4 v + b) / 6 at the interior points of a vertex chain."""
    c = P[chain]
    return (c[:-2] + 4 * c[1:-1] + c[2:]) / 6


def test_boundary_faces_use_phantom_points_edge_only():
    nx, ny = 6, 5
    P, faces = grid_cage(nx, ny)
    t = topology_from_faces(faces=faces)
    lay = catmull_clark_patches(t, P, boundary="edge-only")
    # Edge-only: the four corner faces (one-face boundary vertices) are irregular; every
    # other face is regular, boundary faces included (phantom points).
    assert len(lay.irregular_faces) == 4
    surfaces = [occ_surface(p) for p in lay.patches]
    # Boundary limit points: cubic B-spline of the boundary vertices (away from corners).
    bottom = [i * (ny + 1) for i in range(nx + 1)]
    left = list(range(ny + 1))
    pts = np.concatenate([_boundary_limit(P, bottom)[1:-1], _boundary_limit(P, left)[1:-1]])
    assert occ_distance(surfaces, pts).max() < 1e-9
    # And the whole boundary curve of the bottom strip is that B-spline: sample it.
    knots = uniform_knots(nx + 1, 3)
    curve = BSpline(knots, P[bottom], 3)
    xs = np.linspace(1.0, nx - 3.0, 13)  # spans away from the corner faces
    assert occ_distance(surfaces, curve(xs)).max() < 1e-9


def test_corner_patches_edge_and_corner():
    nx, ny = 4, 3
    P, faces = grid_cage(nx, ny, seed=5)
    t = topology_from_faces(faces=faces)
    lay = catmull_clark_patches(t, P, boundary="edge-and-corner")
    assert len(lay.irregular_faces) == 0
    assert len(lay.patches) == 1
    surfaces = [occ_surface(p) for p in lay.patches]
    corners = P[[0, ny, nx * (ny + 1), nx * (ny + 1) + ny]]
    # Sharp corners are interpolated (corner phantom points built after the edge ones).
    assert occ_distance(surfaces, corners).max() < 1e-9
    bottom = [i * (ny + 1) for i in range(nx + 1)]
    pts = _boundary_limit(P, bottom)
    assert occ_distance(surfaces, pts).max() < 1e-9


def test_sharp_crease_faces_are_exact_and_hold_the_crease_curve():
    P, faces = torus_cage(16, 8, noise=0.05, seed=7)
    t = topology_from_faces(faces=faces)
    ring = [i * 8 + 0 for i in range(16)]  # the outer equator j = 0
    edges = np.array([[ring[i], ring[(i + 1) % 16]] for i in range(16)])
    lay = catmull_clark_patches(t, P, crease_edges=edges, crease_sharpness=np.full(16, np.inf))
    assert len(lay.irregular_faces) == 0
    # Blocks never straddle the crease: no two neighbours inside a block lie on the two
    # sides of the crease (faces j = 7 and j = 0 of the tube).
    for p in lay.patches:
        for g in (p.faces, p.faces.T):
            pairs = {(int(a) % 8, int(b) % 8) for a, b in zip(g[:-1].ravel(), g[1:].ravel())}
            assert (7, 0) not in pairs and (0, 7) not in pairs
    surfaces = [occ_surface(p) for p in lay.patches]
    # On an infinitely sharp crease the limit is the cubic B-spline of its vertices.
    closed = ring + ring[:2]
    assert occ_distance(surfaces, _boundary_limit(P, closed)).max() < 1e-9


def test_semi_sharp_crease_faces_are_left_to_approximation():
    P, faces = torus_cage(noise=0.0)
    t = topology_from_faces(faces=faces)
    lay = catmull_clark_patches(t, P, crease_edges=np.array([[0, 8]]), crease_sharpness=[1.5])
    assert len(lay.irregular_faces) == 2


def test_doo_sabin_regular_grid_is_the_biquadratic_bspline():
    nx, ny = 6, 5
    P, faces = torus_cage(nx * 2, ny * 2, noise=0.1, seed=2)
    nu, nv = nx * 2, ny * 2
    lay = doo_sabin_patches(topology_from_faces(faces=faces), P)
    # Every vertex is regular on a torus; the patches partition them, packed in a few
    # grids (a ring is cut at half its length: 4 blocks).
    assert sum(p.faces.size for p in lay.patches) == nu * nv
    assert sorted(np.concatenate([p.faces.ravel() for p in lay.patches]).tolist()) == list(
        range(nu * nv)
    )
    assert len(lay.patches) == 4
    # Independent: the periodic biquadratic B-spline of the whole net, by scipy.
    net = P.reshape(nu, nv, 3)
    ext = np.concatenate([net[-1:], net, net[:2]], axis=0)
    ext = np.concatenate([ext[:, -1:], ext, ext[:, :2]], axis=1)
    Tu, Tv = uniform_knots(nu + 3, 2), uniform_knots(nv + 3, 2)
    rng = np.random.default_rng(0)
    u, v = rng.uniform(0, nu, 40), rng.uniform(0, nv, 40)
    bu = BSpline.design_matrix(u, Tu, 2).toarray()
    bv = BSpline.design_matrix(v, Tv, 2).toarray()
    ref = np.einsum("ki,ijd,kj->kd", bu, ext, bv)
    surfaces = [occ_surface(p) for p in lay.patches]
    assert occ_distance(surfaces, ref).max() < 1e-9


@pytest.mark.parametrize("boundary", ["edge-only", "edge-and-corner"])
def test_irregular_open_grid_fit_meets_tolerance(boundary):
    P, faces = grid_cage(4, 4, seed=9)
    # Under edge-only the corner faces are irregular (crease vertex with one face).
    t = topology_from_faces(faces=faces)
    res = catmull_clark_limit_patches(t, P, boundary=boundary, tol=1e-3)
    assert res.max_deviation <= 1e-3
    if boundary == "edge-and-corner":
        assert len(res.fitted) == 0
    else:
        assert len(res.fitted) == 4


def test_bad_input_is_a_typed_error():
    P, faces = torus_cage()
    t = topology_from_faces(faces=faces)
    bad = P.copy()
    bad[3, 1] = np.nan
    with pytest.raises(GeometryError, match="vertex 3"):
        catmull_clark_patches(t, bad)
    with pytest.raises(ParameterError):
        catmull_clark_patches(t, P[:, :2])
    with pytest.raises(ParameterError, match="tol"):
        catmull_clark_limit_patches(t, P, tol=-1.0)


# --------------------------------------------------------------------------------------
# Non-uniform and rational


def _tensor_intervals(t, nu, nv, du, dv):
    """Edge intervals of the torus grid: du[i] on edges (i, j)-(i+1, j), dv[j] likewise."""
    e = t.edges
    i0, j0 = e[:, 0] // nv, e[:, 0] % nv
    i1, j1 = e[:, 1] // nv, e[:, 1] % nv
    along_u = j0 == j1
    first_i = np.where((i0 + 1) % nu == i1, i0, i1)
    first_j = np.where((j0 + 1) % nv == j1, j0, j1)
    return np.where(along_u, du[first_i], dv[first_j])


def test_nurbs_torus_cage_gives_exact_torus_patches():
    from cgdsl.kernel.subdivision.nonuniform_shapes import nurbs_torus_cage

    R, r = 3.0, 1.0
    c = nurbs_torus_cage(R, r)
    lay = catmull_clark_patches(c.topology, c.points, weights=c.weights, edge_intervals=c.intervals)
    assert len(lay.irregular_faces) == 0 and len(lay.patches) == 4
    assert all(p.weights is not None for p in lay.patches)
    rng = np.random.default_rng(0)
    for p in lay.patches:
        (u0, u1), (v0, v1) = p.domain
        X = p.evaluate(rng.uniform(u0, u1, 100), rng.uniform(v0, v1, 100))
        # Independent: the implicit torus (sqrt(x^2 + y^2) - R)^2 + z^2 = r^2.
        assert np.abs(np.hypot(np.hypot(X[:, 0], X[:, 1]) - R, X[:, 2]) - r).max() < 1e-12


def test_nonuniform_patches_survive_a_refinement_step():
    """The limit does not change under refinement: the patches of the cage and those of
    its NU Catmull-Clark refinement (the non-uniform engineer's rules and interval
    update) describe the same surface."""
    from cgdsl.kernel.subdivision.nonuniform import nu_subdivide

    nu, nv = 12, 8
    P, faces = torus_cage(nu, nv, noise=0.1, seed=11)
    t = topology_from_faces(faces=faces)
    rng = np.random.default_rng(5)
    d = _tensor_intervals(t, nu, nv, rng.uniform(0.3, 2.0, nu), rng.uniform(0.3, 2.0, nv))
    lay = catmull_clark_patches(t, P, edge_intervals=d)
    assert len(lay.irregular_faces) == 0
    X1, t1, d1, _ = nu_subdivide(P, t, "nu-catmull-clark", d, levels=1)
    lay1 = catmull_clark_patches(t1, X1, edge_intervals=d1)
    assert len(lay1.irregular_faces) == 0
    fine = [occ_surface(p) for p in lay1.patches]
    pts = []
    for p in lay.patches:
        (u0, u1), (v0, v1) = p.domain
        pts.append(p.evaluate(rng.uniform(u0, u1, 8), rng.uniform(v0, v1, 8)))
    assert occ_distance(fine, np.concatenate(pts)).max() < 1e-9
    # Unequal intervals really change the surface (the test is not vacuous).
    uni = [occ_surface(p) for p in catmull_clark_patches(t, P).patches]
    assert occ_distance(uni, np.concatenate(pts)).max() > 1e-3


def test_non_tensor_intervals_are_not_exact():
    P, faces = torus_cage(8, 6)
    t = topology_from_faces(faces=faces)
    d = np.ones(t.n_edges)
    d[0] = 2.0  # one edge differs from its opposite edge
    lay = catmull_clark_patches(t, P, edge_intervals=d)
    assert len(lay.patches) == 0 and len(lay.irregular_faces) == t.n_faces


def test_padded_submesh_gives_the_same_limit_samples():
    """Refining only the irregular faces plus two rings reproduces the samples that
    refining the whole mesh gives (the limit over a face depends on its one-ring)."""
    from cgdsl.kernel.patches.fitting import padded_submesh, sample_irregular
    from cgdsl.kernel.subdivision.refine import Tags

    P, faces = torus_cage(10, 8, noise=0.05, seed=3)
    t = topology_from_faces(faces=faces)
    irr = np.array([0, 1, 2, 9])  # pretend these need fitting: any faces work
    sub_t, sub_P, sub_tags, sub_irr = padded_submesh(t, P, Tags(), irr)
    assert sub_t.n_faces < t.n_faces
    a = sample_irregular(sub_t, sub_P, sub_tags, "edge-only", sub_irr, 3)
    b = sample_irregular(t, P, Tags(), "edge-only", irr, 3)
    assert np.abs(a.grid - b.grid).max() < 1e-12
    assert a.nets.shape == b.nets.shape and np.abs(a.nets - b.nets).max() < 1e-12


def test_nurbs_sphere_cage_gives_exact_sphere_patches():
    """Open cage (the poles are boundary loops of coincident vertices): the knot
    intervals are continued by reflection across the boundary."""
    from cgdsl.kernel.subdivision.nonuniform_shapes import nurbs_sphere_cage

    c = nurbs_sphere_cage(2.0)
    lay = catmull_clark_patches(c.topology, c.points, weights=c.weights, edge_intervals=c.intervals)
    assert len(lay.irregular_faces) == 0 and len(lay.patches) == 2
    rng = np.random.default_rng(1)
    for p in lay.patches:
        (u0, u1), (v0, v1) = p.domain
        X = p.evaluate(rng.uniform(u0, u1, 100), rng.uniform(v0, v1, 100))
        assert np.abs(np.linalg.norm(X, axis=1) - 2.0).max() < 1e-12


def test_nonuniform_open_grid_survives_a_refinement_step():
    from cgdsl.kernel.subdivision.nonuniform import nu_subdivide

    nx, ny = 7, 6
    P, faces = grid_cage(nx, ny, seed=4)
    t = topology_from_faces(faces=faces)
    rng = np.random.default_rng(8)
    du, dv = rng.uniform(0.5, 2.0, nx), rng.uniform(0.5, 2.0, ny)
    e = t.edges
    i0, j0, i1 = e[:, 0] // (ny + 1), e[:, 0] % (ny + 1), e[:, 1] // (ny + 1)
    along_u = i0 != i1
    iu = np.minimum(np.minimum(i0, i1), nx - 1)
    jv = np.minimum(np.minimum(j0, e[:, 1] % (ny + 1)), ny - 1)
    d = np.where(along_u, du[iu], dv[jv])
    lay = catmull_clark_patches(t, P, edge_intervals=d)
    # Not exact: the edge-only corner faces, and beside each the two faces along whose
    # boundary the boundary curve turns round the corner (its knot intervals there are
    # those of the other side, so the surface is no tensor product).
    assert len(lay.patches) and len(lay.irregular_faces) == 12
    X1, t1, d1, _ = nu_subdivide(P, t, "nu-catmull-clark", d, levels=1)
    lay1 = catmull_clark_patches(t1, X1, edge_intervals=d1)
    fine = [occ_surface(p) for p in lay1.patches]
    pts = []
    for p in lay.patches:
        (u0, u1), (v0, v1) = p.domain
        pts.append(p.evaluate(rng.uniform(u0, u1, 6), rng.uniform(v0, v1, 6)))
    assert occ_distance(fine, np.concatenate(pts)).max() < 1e-9


def test_unreachable_tolerance_is_a_clear_error():
    """A sharp corner tagged on a vertex with smooth edges makes the limit singular there
    (|p - v| shrinks like r^0.6): the fit cannot reach a tight tolerance and says so."""
    V = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    F = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]
    t = topology_from_faces(faces=F)
    with pytest.raises(GeometryError, match="could not approximate"):
        catmull_clark_limit_patches(
            t,
            V,
            corner_vertices=np.array([7]),
            corner_sharpness=np.array([np.inf]),
            tol=1e-4,
            sample_levels=3,
            max_segments=4,
        )
    # best_effort: the fit is returned with the distance it reached (what queries
    # add to their error bound, as measured at the fitter's check points).
    lay = catmull_clark_limit_patches(
        t,
        V,
        corner_vertices=np.array([7]),
        corner_sharpness=np.array([np.inf]),
        tol=1e-4,
        sample_levels=3,
        max_segments=4,
        best_effort=True,
    )
    assert lay.max_deviation > 1e-4 and len(lay.fitted) > 0
    assert lay.max_deviation < 0.1  # a fit, not garbage: the cube is 2 across


def test_high_valence_cages_are_refused_before_fitting():
    """A 40-valent fan (measured: 32 s and 3.6 GB of fitting before this check) is refused
    at once with a clear error."""
    from cgdsl.errors import GeometryError
    from cgdsl.kernel.patches.fitting import MAX_FIT_DEGREE, catmull_clark_limit_patches

    n = 40
    ang = np.linspace(0, 2 * np.pi, n, endpoint=False)
    P = np.vstack([np.c_[np.cos(ang), np.sin(ang), np.zeros(n)], [0, 0, 1], [0, 0, -1]])
    faces = [[i, (i + 1) % n, n] for i in range(n)] + [[(i + 1) % n, i, n + 1] for i in range(n)]
    with pytest.raises(GeometryError, match=f"valence 40.*limited to {MAX_FIT_DEGREE}"):
        catmull_clark_limit_patches(topology_from_faces(faces=faces), P)


# --------------------------------------------------------------------------------------
# Doo-Sabin: fitted patches around extraordinary points

CUBE_V = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
CUBE_F = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]


def _centroids(P, faces):
    """Face centroids with plain loops (every Doo-Sabin face centroid is a limit point)."""
    return np.array([np.mean([P[v] for v in f], axis=0) for f in faces])


def test_doo_sabin_samples_follow_the_biquadratic_parametrisation():
    """On a regular torus the sampled data of a vertex's domain (dyadic grid of fine
    face centroids, and points of the regular fine vertices' nets) are the periodic
    biquadratic B-spline (scipy) over the vertex's unit square, in one of its four
    orientation-preserving frames: the tracking through dual_split keeps the cells in
    place and the nets in the cells' frame."""
    from cgdsl.kernel.patches.doo_sabin import first_corners, sample_doo_sabin

    nu, nv = 8, 6
    P, faces = torus_cage(nu, nv, noise=0.1, seed=5)
    t = topology_from_faces(faces=faces)
    net = P.reshape(nu, nv, 3)
    ext = np.concatenate([net[-1:], net, net[:2]], axis=0)
    ext = np.concatenate([ext[:, -1:], ext, ext[:, :2]], axis=1)
    Tu, Tv = uniform_knots(nu + 3, 2), uniform_knots(nv + 3, 2)

    def spline(u, v):
        bu = BSpline.design_matrix(np.mod(u, nu), Tu, 2).toarray()
        bv = BSpline.design_matrix(np.mod(v, nv), Tv, 2).toarray()
        return np.einsum("ki,ijd,kj->kd", bu, ext, bv)

    frames = [
        lambda U, V: (U, V),
        lambda U, V: (1 - V, U),
        lambda U, V: (1 - U, 1 - V),
        lambda U, V: (V, 1 - U),
    ]
    verts = np.array([0, 7, 20, 47])
    smp = sample_doo_sabin(t, P, first_corners(t)[verts], 3)
    N = smp.N
    assert N == 8 and smp.degree == 2
    pts, _ = smp.samples(np.array([0.3, 0.8]), with_grid=True)
    g = np.arange(N + 1) / N
    GU, GV = (x.ravel() for x in np.meshgrid(g, g, indexing="ij"))
    for d, v in enumerate(verts):
        i, j = divmod(int(v), nv)
        errs = []
        for fr in frames:
            a, b = fr(GU, GV)
            errs.append(np.abs(spline(i + a, j + b) - smp.grid[d].reshape(-1, 3)).max())
        best = int(np.argmin(errs))
        assert errs[best] < 1e-12, errs
        U, V, Y = pts[d]
        a, b = frames[best](U, V)
        assert np.abs(spline(i + a, j + b) - Y).max() < 1e-12


def test_doo_sabin_all_regular_torus_gives_the_same_exact_patches():
    from cgdsl.kernel.patches.doo_sabin import doo_sabin_limit_patches

    P, faces = torus_cage(12, 8, noise=0.05, seed=3)
    t = topology_from_faces(faces=faces)
    lp = doo_sabin_limit_patches(t, P)
    lay = doo_sabin_patches(t, P)
    assert lp.fitted == () and lp.max_deviation == 0.0 and lp.base_levels == 0
    assert len(lp.exact) == len(lay.patches) == 4
    for a, b in zip(lp.exact, lay.patches):
        assert np.array_equal(a.poles, b.poles) and np.array_equal(a.knots_u, b.knots_u)
        assert np.array_equal(a.knots_v, b.knots_v) and np.array_equal(a.faces, b.faces)


def _subdivided_cube():
    """A cube cage with every face split into 2x2 (Catmull-Clark topology, points on the
    cube's surface): valence 3 at the corners, 4 elsewhere."""
    from cgdsl.kernel.subdivision.refine import refine_levels

    (st,) = refine_levels(topology_from_faces(faces=CUBE_F), "catmull-clark", 1)
    X = st.matrix @ CUBE_V
    X = X / np.abs(X).max(axis=1, keepdims=True)  # back onto the cube
    return X * 10, st.topology.faces()


@pytest.mark.parametrize("case", ["cube", "subdivided_cube"])
def test_doo_sabin_fit_meets_tol_and_interpolates_the_extraordinary_points(case):
    """The fitted patches' corners are the base faces' centroids (exact limit points,
    the n-gon centroids included); independent limit points (face centroids six levels
    down, by refine) lie within tol of the patches (OCCT projection); every patch's
    normal points out of the convex cage."""
    from cgdsl.kernel.patches.doo_sabin import doo_sabin_limit_patches
    from cgdsl.kernel.subdivision.refine import refine_levels

    P, faces = (CUBE_V * 10, CUBE_F) if case == "cube" else _subdivided_cube()
    t = topology_from_faces(faces=faces)
    tol = 0.02
    lp = doo_sabin_limit_patches(t, P, tol=tol)
    assert 0 < lp.max_deviation <= tol and lp.base_levels == 1
    n_exact = sum(p.faces.size for p in lp.exact)
    if case == "cube":
        assert n_exact == 0 and len(lp.fitted) == 24
    else:
        assert n_exact > 0 and len(lp.fitted) == 24  # 8 corners x 3 patches
    (step,) = refine_levels(t, "doo-sabin", 1)
    X1 = step.matrix @ P
    base = step.topology.faces()
    cent = _centroids(X1, base)
    # Corners of fitted patch of base vertex v: centroids of the faces around v.
    for v, p in zip(lp.fitted_faces, lp.fitted):
        around = {i for i, f in enumerate(base) if v in f}
        corners = [p.poles[0, 0], p.poles[-1, 0], p.poles[-1, -1], p.poles[0, -1]]
        for c in corners:
            assert min(np.abs(cent[i] - c).max() for i in around) < 1e-12
    steps = refine_levels(t, "doo-sabin", 6)
    X = P
    for s in steps:
        X = s.matrix @ X
    fine = _centroids(X, steps[-1].topology.faces())
    rng = np.random.default_rng(1)
    pick = fine[rng.choice(len(fine), 150, replace=False)]
    # The n-gon centroids (extraordinary points) and the limit points nearest them.
    ngons = np.array([c for c, f in zip(cent, base) if len(f) != 4])
    near = np.concatenate(
        [fine[np.argsort(np.linalg.norm(fine - c, axis=1))[:6]] for c in ngons]
    )
    surfaces = [occ_surface(p) for p in lp.exact + lp.fitted]
    d = occ_distance(surfaces, np.concatenate([pick, ngons, near]))
    assert d.max() <= tol, d.max()
    for p in lp.exact + lp.fitted:
        (u0, u1), (v0, v1) = p.domain
        um, vm, h = (u0 + u1) / 2, (v0 + v1) / 2, 1e-5
        du = p.evaluate([um + h], [vm]) - p.evaluate([um - h], [vm])
        dv = p.evaluate([um], [vm + h]) - p.evaluate([um], [vm - h])
        assert np.dot(np.cross(du[0], dv[0]), p.evaluate([um], [vm])[0]) > 0


def test_doo_sabin_open_or_high_valence_cages_are_refused():
    from cgdsl.kernel.patches.doo_sabin import doo_sabin_limit_patches
    from cgdsl.kernel.patches.fitting import MAX_FIT_DEGREE

    P, faces = grid_cage(3, 3)
    with pytest.raises(GeometryError, match="open"):
        doo_sabin_limit_patches(topology_from_faces(faces=faces), P)
    n = 17
    ang = np.linspace(0, 2 * np.pi, n, endpoint=False)
    Q = np.vstack([np.c_[np.cos(ang), np.sin(ang), np.zeros(n)], [0, 0, 1], [0, 0, -1]])
    fan = [[i, (i + 1) % n, n] for i in range(n)] + [[(i + 1) % n, i, n + 1] for i in range(n)]
    with pytest.raises(GeometryError, match=f"valence 17.*limited to {MAX_FIT_DEGREE}"):
        doo_sabin_limit_patches(topology_from_faces(faces=fan), Q)

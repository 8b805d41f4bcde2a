"""``cgdsl subdivide`` per scheme: which options each scheme takes (help and usage errors),
``--mu`` output, ``--limit`` normals and ``--tol`` depth, against independent facts.

References written here: the affine-frame corner rule (18.5.1) by hand on a cube, face
centroids (Theorem 18.5.1), distances to a much finer refinement, trimesh's OBJ reader.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from cgdsl import cli
from cgdsl.eval.surfaces import SCHEMES

# A unit cube, faces counter-clockwise seen from outside (1-based OBJ indices).
CUBE_V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0],
                   [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], dtype=float)
CUBE_F = [[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]]


def write_obj(path: Path, V: np.ndarray, F: list[list[int]]) -> Path:
    lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in V.tolist()]
    lines += ["f " + " ".join(str(i + 1) for i in f) for f in F]
    path.write_text("\n".join(lines) + "\n")
    return path


def read_obj(path: Path) -> tuple[np.ndarray, list[list[int]], np.ndarray]:
    """Vertices, faces (0-based) and vn lines of an OBJ file, parsed here."""
    V, F, N = [], [], []
    for ln in path.read_text().splitlines():
        parts = ln.split()
        if not parts:
            continue
        if parts[0] == "v":
            V.append([float(c) for c in parts[1:4]])
        elif parts[0] == "vn":
            N.append([float(c) for c in parts[1:4]])
        elif parts[0] == "f":
            F.append([int(p.split("/")[0]) - 1 for p in parts[1:]])
    return np.array(V), F, np.array(N).reshape(-1, 3)


@pytest.fixture
def cube(tmp_path: Path) -> Path:
    return write_obj(tmp_path / "cube.obj", CUBE_V, CUBE_F)


def subdivide(*args: str) -> int:
    return cli.main(["subdivide", *args])


def test_the_three_schemes_are_registered():
    assert {"catmull-clark", "doo-sabin", "affine-frame"} <= set(SCHEMES)


# ----------------------------------------------------------------------------- --mu


@pytest.mark.parametrize("mu", [0.1, 0.2])
def test_mu_output_is_the_corner_rule_18_5_1(cube: Path, tmp_path: Path, mu: float):
    """One step: every face corner P_i makes P_i + mu (P_i-1 - P_i) + mu (P_i+1 - P_i)
    (written out here), so each cube face's new face is the face scaled by 1 - 2 mu about
    its centre; the other ratio's points are not in the output (the test has teeth)."""
    out = tmp_path / "af.obj"
    assert subdivide(str(cube), "--scheme", "affine-frame", "--levels", "1", "--mu", str(mu),
                     "-o", str(out)) == 0
    X, F, _ = read_obj(out)
    assert len(X) == 24 and len(F) == 6 + 12 + 8  # NFF + NEF + NVF

    def corner_points(m: float) -> np.ndarray:
        pts = []
        for f in CUBE_F:
            P = CUBE_V[f]
            pts.append(P + m * (np.roll(P, 1, axis=0) - P) + m * (np.roll(P, -1, axis=0) - P))
        return np.concatenate(pts)

    tree = cKDTree(X)
    assert tree.query(corner_points(mu))[0].max() < 1e-12
    other = 0.3 - mu  # the other parametrised value
    assert tree.query(corner_points(other))[0].min() > 1e-3
    # the new face of the bottom face is the bottom square scaled about its centre
    c = np.array([0.5, 0.5, 0.0])
    bottom = [f for f in F if np.allclose(X[f][:, 2], 0.0)]
    assert len(bottom) == 1
    np.testing.assert_allclose(np.abs(X[bottom[0]][:, :2] - c[:2]), 0.5 * (1 - 2 * mu),
                               atol=1e-12)


def test_mu_output_keeps_face_centroids_on_every_level(cube: Path, tmp_path: Path):
    """Theorem 18.5.1: the NFF of a face keeps its centroid at every level, so after three
    levels each cube face centre is still the centroid of an output face; the mesh stays
    closed with Euler characteristic 2."""
    out = tmp_path / "af3.obj"
    assert subdivide(str(cube), "--scheme", "affine-frame", "--levels", "3", "--mu", "0.15",
                     "-o", str(out)) == 0
    X, F, _ = read_obj(out)
    centroids = np.array([X[f].mean(axis=0) for f in F])
    centres = np.array([CUBE_V[f].mean(axis=0) for f in CUBE_F])
    assert cKDTree(centroids).query(centres)[0].max() < 1e-12
    edges = {tuple(sorted((f[i], f[(i + 1) % len(f)]))) for f in F for i in range(len(f))}
    assert len(X) - len(edges) + len(F) == 2


# ---------------------------------------------------------- options per scheme (help)


def test_help_says_which_options_each_scheme_takes(capsys: pytest.CaptureFixture[str]):
    assert subdivide("--help") == 0
    text = capsys.readouterr().out
    listing = text[text.index("schemes:"):]
    blocks: dict[str, str] = {}
    name = None
    for ln in listing.splitlines()[1:]:
        if ln.startswith("  ") and not ln.startswith("   ") and not ln.startswith("  ("):
            name = ln.strip()
            blocks[name] = ""
        elif name:
            blocks[name] += ln + "\n"
    for scheme in ("catmull-clark", "doo-sabin", "affine-frame"):
        takes = blocks[scheme].split("takes:")[1].split("(not")[0]
        flags = {f.strip() for f in takes.replace("\n", " ").split(",")}
        opts = SCHEMES[scheme].options
        expect = {f"--{o}" for o in opts if o in ("boundary", "limit", "mu", "tol", "knots")}
        assert flags == (expect or {"only --levels"}), (scheme, flags)
    assert "--limit" not in blocks["doo-sabin"].split("(not")[0]
    assert "--mu" in blocks["affine-frame"].split("(not")[0]


@pytest.mark.parametrize("scheme", ["doo-sabin", "affine-frame"])
def test_boundary_options_are_usage_errors_naming_what_the_scheme_takes(
    cube: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], scheme: str
):
    out = tmp_path / "o.obj"
    assert subdivide(str(cube), "--scheme", scheme, "--levels", "1", "--boundary",
                     "edge-and-corner", "-o", str(out)) == 2
    err = capsys.readouterr().err
    assert f"scheme `{scheme}` does not take --boundary" in err
    assert "boundary rule is fixed" in err and "it takes:" in err
    assert "Traceback" not in err and not out.exists()
    # the default value is accepted by every scheme
    assert subdivide(str(cube), "--scheme", scheme, "--levels", "1", "--boundary",
                     "edge-only", "-o", str(out)) == 0


@pytest.mark.parametrize("scheme", ["doo-sabin", "affine-frame"])
def test_limit_is_a_clear_usage_error_for_the_dual_schemes(
    cube: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], scheme: str
):
    out = tmp_path / "o.obj"
    assert subdivide(str(cube), "--scheme", scheme, "--levels", "1", "--limit",
                     "-o", str(out)) == 2
    err = capsys.readouterr().err
    assert f"scheme `{scheme}` does not take --limit" in err
    assert "face cent" in err and "it takes:" in err and not out.exists()


# ----------------------------------------------------------------------------- --limit


def test_limit_obj_has_one_normal_per_vertex_matching_the_refined_surface(
    cube: Path, tmp_path: Path
):
    """``--limit -o X.obj`` writes ``vn`` lines (one per vertex, faces ``a//a``); trimesh
    reads the same normals; they are the normals of the cube's surface refined 6 more
    levels (one-ring face normals of a ``--levels 8`` run at the same vertices)."""
    trimesh = pytest.importorskip("trimesh")
    out = tmp_path / "lim.obj"
    assert subdivide(str(cube), "--scheme", "catmull-clark", "--levels", "2", "--limit",
                     "-o", str(out)) == 0
    X, F, N = read_obj(out)
    assert len(N) == len(X) == 98
    assert all(ln.split()[1].count("//") == 1 for ln in out.read_text().splitlines()
               if ln.startswith("f "))
    mesh = trimesh.load(str(out), process=False)
    assert mesh.vertices.shape == X.shape and len(mesh.faces) == 2 * len(F)
    np.testing.assert_allclose(mesh.vertices, X, atol=1e-12)
    np.testing.assert_allclose(mesh.vertex_normals, N, atol=1e-12)

    fine = tmp_path / "fine.obj"
    assert subdivide(str(cube), "--scheme", "catmull-clark", "--levels", "8",
                     "-o", str(fine)) == 0
    Y, G, none = read_obj(fine)
    assert len(none) == 0  # no --limit, no normals
    q = Y[np.array(G)]
    fn = np.cross(q[:, 2] - q[:, 0], q[:, 3] - q[:, 1])
    acc = np.zeros_like(Y)
    np.add.at(acc, np.array(G).ravel(), np.repeat(fn, 4, axis=0))
    # the level-2 limit points are points of the fine mesh's limit too: match each one to
    # the fine vertex closest to it (the vertex points of a vertex converge to its limit)
    _, near = cKDTree(Y).query(X)
    fine_n = acc[near] / np.linalg.norm(acc[near], axis=1, keepdims=True)
    assert np.linalg.norm(fine_n - N, axis=1).max() < 1e-3


# ------------------------------------------------------------------------------- --tol


@pytest.mark.parametrize("scheme,extra", [("doo-sabin", []), ("affine-frame", ["--mu", "0.2"])])
def test_tol_output_is_within_tol_of_a_finer_run(cube: Path, tmp_path: Path, scheme, extra):
    """``--tol`` for the dual schemes: the output vertices are within tol of the vertices
    of a run three levels deeper (which are within 1/8 of that bound of the surface)."""
    out, fine = tmp_path / "t.obj", tmp_path / "f.obj"
    assert subdivide(str(cube), "--scheme", scheme, "--levels", "1", "--tol", "0.03",
                     *extra, "-o", str(out)) == 0
    X, F, _ = read_obj(out)
    levels = int(round(np.log(len(F) / 6) / np.log(4)))  # the cube's faces grow about 4-fold
    assert levels >= 3
    assert subdivide(str(cube), "--scheme", scheme, "--levels", str(levels + 3), *extra,
                     "-o", str(fine)) == 0
    Y, _, _ = read_obj(fine)
    assert cKDTree(Y).query(X)[0].max() <= 0.03


@pytest.mark.parametrize("scheme", ["nu-doo-sabin"])  # nu-catmull-clark takes --tol now
def test_tol_for_the_nonuniform_schemes_is_a_usage_error_that_says_why(
    cube: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], scheme: str
):
    out = tmp_path / "o.obj"
    assert subdivide(str(cube), "--scheme", scheme, "--levels", "1", "--tol", "0.01",
                     "-o", str(out)) == 2
    err = capsys.readouterr().err
    assert f"scheme `{scheme}` does not take --tol" in err
    assert "no exact limit points" in err and "give `levels` instead" in err
    assert not out.exists()

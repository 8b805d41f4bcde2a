"""The z-buffer rasterizer against exact pixel counts and depth order."""

from __future__ import annotations

import numpy as np

from cgdsl.render.raster import draw_lines, rasterize_triangles


def _quad(x0: float, y0: float, x1: float, y1: float, z: float) -> tuple[np.ndarray, ...]:
    xy = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)
    return xy, np.full(4, z), np.array([[0, 1, 2], [0, 2, 3]])


def test_rectangle_covers_exactly_the_pixel_centres_inside() -> None:
    # pixel centres at i + 0.5: [2.2, 9.7] x [1.1, 5.6] holds centres 2.5..9.5 x 1.5..5.5
    xy, z, t = _quad(2.2, 1.1, 9.7, 5.6, 1.0)
    tri, depth = rasterize_triangles(xy, z, t, 16, 8)
    covered = tri >= 0
    want = np.zeros((8, 16), bool)
    want[1:6, 2:10] = True
    assert (covered == want).all()
    assert np.allclose(depth[covered], 1.0)


def test_shared_diagonal_leaves_no_crack() -> None:
    xy, z, t = _quad(0.0, 0.0, 37.0, 23.0, 0.5)
    tri, _ = rasterize_triangles(xy, z, t, 37, 23)
    assert (tri >= 0).all()


def test_nearer_triangle_wins_in_either_order() -> None:
    a_xy, a_z, a_t = _quad(0, 0, 10, 10, 2.0)
    b_xy, b_z, b_t = _quad(5, 0, 15, 10, 1.0)
    xy = np.concatenate([a_xy, b_xy])
    z = np.concatenate([a_z, b_z])
    for t in (np.concatenate([a_t, b_t + 4]), np.concatenate([b_t + 4, a_t])):
        tri, depth = rasterize_triangles(xy, z, t, 16, 10)
        near = np.isin(tri, np.flatnonzero((t >= 4).all(axis=1)))
        assert near[:, 5:15].all() and not near[:, :5].any()
        assert np.allclose(depth[:, 6:14], 1.0, atol=1e-6)


def test_back_faces_are_culled_only_when_asked() -> None:
    xy = np.array([[1, 1], [1, 9], [9, 1]], float)  # counter-clockwise on a y-down screen
    z = np.zeros(3)
    t = np.array([[0, 1, 2]])
    front, _ = rasterize_triangles(xy, z, t, 10, 10, cull_back=True)
    back, _ = rasterize_triangles(xy, z, t[:, ::-1], 10, 10, cull_back=True)
    both, _ = rasterize_triangles(xy, z, t[:, ::-1], 10, 10)
    assert (front >= 0).sum() > 20 and (back >= 0).sum() == 0 and (both >= 0).sum() > 20


def test_lines_respect_the_depth_buffer() -> None:
    img = np.zeros((10, 20, 3))
    depth = np.full((10, 20), np.inf)
    depth[:, 10:] = 0.0  # a surface in front of the right half
    drawn = draw_lines(img, depth, np.array([[0.5, 5.5]]), np.array([1.0]),
                       np.array([[19.5, 5.5]]), np.array([1.0]), np.array([[1.0, 0, 0]]),
                       width_px=1)
    assert drawn[5, :10].all() and not drawn[5, 11:].any()

"""Cameras for the renderer: named views (orthographic, fitted to the scene) and explicit
eye/center/up cameras (perspective).

World axes are cgdsl's: millimetres, +Z up. Screen coordinates are pixels, x right, y down.

Must not import cgdsl.eval, cgdsl.geometry or cgdsl.kernel.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["VIEWS", "Camera", "named_view", "look_at", "parse_camera"]

#: view name -> (direction from the centre towards the eye, up vector)
VIEWS: dict[str, tuple[tuple[float, float, float], tuple[float, float, float]]] = {
    "iso": ((1.0, -1.0, 0.8), (0.0, 0.0, 1.0)),
    "iso-back": ((-1.0, 1.0, 0.8), (0.0, 0.0, 1.0)),
    "iso-below": ((1.0, -1.0, -0.8), (0.0, 0.0, 1.0)),
    "front": ((0.0, -1.0, 0.0), (0.0, 0.0, 1.0)),
    "back": ((0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
    "right": ((1.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
    "left": ((-1.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
    "top": ((0.0, 0.0, 1.0), (0.0, 1.0, 0.0)),
    "bottom": ((0.0, 0.0, -1.0), (0.0, -1.0, 0.0)),
}


@dataclass(frozen=True)
class Camera:
    """A camera: ``rotation`` rows are the screen right, screen up and towards-the-eye axes.

    Orthographic when ``fov`` is None (``scale`` pixels per world unit), else perspective
    with vertical field of view ``fov`` degrees seen from ``eye``.
    """

    eye: np.ndarray
    rotation: np.ndarray
    width: int
    height: int
    scale: float = 1.0
    center_px: tuple[float, float] = (0.0, 0.0)
    fov: float | None = None
    pan: tuple[float, float] = (0.0, 0.0)

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(xy pixels (N, 2), depth (N,)) of world points; depth grows away from the eye."""
        p = (np.asarray(points, dtype=np.float64) - self.eye) @ self.rotation.T
        depth = -p[:, 2]
        if self.fov is None:
            sx, sy = p[:, 0] * self.scale, p[:, 1] * self.scale
        else:
            f = 0.5 * self.height / np.tan(np.radians(self.fov) / 2)
            dz = np.maximum(depth, 1e-9 * (1 + np.abs(depth).max(initial=0)))
            sx, sy = f * p[:, 0] / dz, f * p[:, 1] / dz
        xy = np.stack([self.width / 2 + sx - self.pan[0], self.height / 2 - sy + self.pan[1]],
                      axis=1)
        return xy, depth

    @property
    def view_dir(self) -> np.ndarray:
        """Unit vector from the eye into the scene (orthographic views)."""
        return -self.rotation[2]


def _frame(direction: np.ndarray, up: np.ndarray) -> np.ndarray:
    back = direction / np.linalg.norm(direction)
    right = np.cross(up, back)
    if np.linalg.norm(right) < 1e-9:
        right = np.cross(np.array([0.0, 1.0, 0.0]), back)
    right /= np.linalg.norm(right)
    up2 = np.cross(back, right)
    return np.stack([right, up2, back])


def named_view(name: str, bounds: np.ndarray, width: int, height: int,
               margin: float = 0.08) -> Camera:
    """An orthographic camera looking along view ``name`` at the box ``bounds`` (2, 3),
    scaled so the box's projection fills the image up to ``margin``.

    Raises:
        ValueError: unknown view name.
    """
    if name not in VIEWS:
        raise ValueError(f"unknown view '{name}' (use {', '.join(sorted(VIEWS))})")
    d, up = VIEWS[name]
    rot = _frame(np.array(d, dtype=np.float64), np.array(up, dtype=np.float64))
    lo, hi = np.asarray(bounds[0], float), np.asarray(bounds[1], float)
    center = (lo + hi) / 2
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                        for z in (lo[2], hi[2])])
    q = (corners - center) @ rot.T
    ext = q.max(axis=0) - q.min(axis=0)
    mid = (q.max(axis=0) + q.min(axis=0)) / 2
    radius = float(np.linalg.norm(hi - lo)) or 1.0
    sx = ext[0] if ext[0] > 1e-12 * radius else radius
    sy = ext[1] if ext[1] > 1e-12 * radius else radius
    scale = min(width * (1 - 2 * margin) / sx, height * (1 - 2 * margin) / sy)
    eye = center + rot[0] * mid[0] + rot[1] * mid[1] + rot[2] * (2 * radius + 1)
    return Camera(eye=eye, rotation=rot, width=width, height=height, scale=float(scale))


def look_at(eye: np.ndarray, center: np.ndarray, up: np.ndarray, width: int, height: int,
            fov: float = 35.0) -> Camera:
    """A perspective camera at ``eye`` looking at ``center``."""
    eye = np.asarray(eye, dtype=np.float64)
    direction = eye - np.asarray(center, dtype=np.float64)
    if np.linalg.norm(direction) == 0:
        raise ValueError("camera eye and center are the same point")
    rot = _frame(direction, np.asarray(up, dtype=np.float64))
    return Camera(eye=eye, rotation=rot, width=width, height=height, fov=fov)


def parse_camera(text: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``"ex,ey,ez,cx,cy,cz,ux,uy,uz"`` (up optional: +Z) -> (eye, center, up).

    Raises:
        ValueError: not 6 or 9 finite numbers, eye = center, a zero up vector.
    """
    try:
        nums = [float(s) for s in text.replace(";", ",").split(",") if s.strip()]
    except ValueError:
        raise ValueError(f"--camera needs numbers eye,center[,up], got {text!r}") from None
    if len(nums) not in (6, 9) or not all(np.isfinite(nums)):
        raise ValueError(f"--camera needs 6 or 9 numbers (eye,center[,up]), got {text!r}")
    up = nums[6:9] if len(nums) == 9 else [0.0, 0.0, 1.0]
    eye, center = np.array(nums[0:3]), np.array(nums[3:6])
    if max(abs(x) for x in nums) > 1e12:
        raise ValueError("--camera: coordinates beyond 1e12 cannot be drawn")
    if np.linalg.norm(eye - center) == 0:
        raise ValueError("--camera: the eye and the center are the same point")
    if np.linalg.norm(up) == 0:
        raise ValueError("--camera: the up vector is zero")
    return eye, center, np.array(up)

"""A pinhole camera that orbits a scene and makes one ray per pixel."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from meshfix.defaults import DEFAULT_FOV, DEFAULT_VIEW  # noqa: F401 - defined there for the CLI
from meshfix.errors import MeshError

FIT_MARGIN = 0.9
"""The bounding sphere fills the frame up to this margin."""


@dataclass(frozen=True)
class Camera:
    """A pinhole camera.

    Attributes
    ----------
    eye : (3,) float64
    forward, right, up : (3,) float64
        Orthonormal frame; the image's rows go along −up, its columns along right.
    fov : float
        Vertical field of view in degrees.
    width, height : int
        Image size in pixels.
    """

    eye: np.ndarray
    forward: np.ndarray
    right: np.ndarray
    up: np.ndarray
    fov: float
    width: int
    height: int

    def rays(self):
        """One ray through each pixel centre, row-major from the top-left.

        Returns
        -------
        origins : (h·w, 3) float64
        directions : (h·w, 3) float64
            Unit length.
        """
        h, w = self.height, self.width
        tan = np.tan(np.radians(self.fov) / 2)
        ys = (1 - 2 * (np.arange(h) + 0.5) / h) * tan
        xs = (2 * (np.arange(w) + 0.5) / w - 1) * tan * w / h
        X, Y = np.meshgrid(xs, ys)  # (h, w)
        directions = (self.forward[None, None] + X[..., None] * self.right + Y[..., None] * self.up).reshape(-1, 3)
        directions /= np.linalg.norm(directions, axis=1)[:, None]
        origins = np.broadcast_to(self.eye, directions.shape).copy()
        return origins, directions


AXES = {"x": 0, "y": 1, "z": 2}


def orbit_camera(bounds, *, view=DEFAULT_VIEW, fov=DEFAULT_FOV, size=(800, 600), up="z") -> Camera:
    """A camera looking at the centre of ``bounds`` from azimuth/elevation ``view``, framing it.

    Parameters
    ----------
    bounds : (2, 3) float64
        Box to frame (its bounding sphere fits the image).
    view : (float, float)
        Azimuth about the up axis and elevation above the plane normal to it,
        in degrees.
    fov : float
        Vertical field of view, in (0, 180) degrees.
    size : (int, int)
        Width and height in pixels.
    up : {"x", "y", "z"}
        The world axis that points up in the image (scanned meshes are often +y up).

    Example
    -------
    >>> cam = orbit_camera([[-1, -1, -1], [1, 1, 1]], size=(4, 3))
    >>> origins, directions = cam.rays()
    >>> origins.shape, directions.shape
    ((12, 3), (12, 3))
    """
    lo, hi = np.asarray(bounds, dtype=np.float64).reshape(2, 3)
    w, h = (int(s) for s in size)
    if w < 1 or h < 1:
        raise MeshError(f"image size must be at least 1x1, got {w}x{h}")
    if not 0 < fov < 180:
        raise MeshError(f"fov must be in (0, 180) degrees, got {fov}")
    center = 0.5 * (lo + hi)
    radius = 0.5 * float(np.linalg.norm(hi - lo)) or 1.0
    if up not in AXES:
        raise MeshError(f"up must be one of x, y, z, got {up!r}")
    if not all(np.isfinite(view)):
        raise MeshError(f"view must be finite degrees, got {view}")
    # axes (u, v, w) with w up, right-handed
    w_ax = AXES[up]
    u_ax, v_ax = (w_ax + 1) % 3, (w_ax + 2) % 3
    az, el = np.radians(view[0]), np.radians(view[1])
    back = np.zeros(3)
    back[u_ax] = np.cos(el) * np.cos(az)
    back[v_ax] = np.cos(el) * np.sin(az)
    back[w_ax] = np.sin(el)
    half = np.radians(fov) / 2
    half = min(half, np.arctan(np.tan(half) * w / h))  # fit the narrower side
    dist = FIT_MARGIN * radius / np.sin(half)
    eye = center + dist * back
    forward = -back
    world_up = np.eye(3)[w_ax] if abs(np.cos(el)) > 1e-6 else np.eye(3)[u_ax]
    right = np.cross(forward, world_up)
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    return Camera(eye=eye, forward=forward, right=right, up=up, fov=float(fov), width=w, height=h)

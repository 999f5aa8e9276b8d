"""A pinhole camera that orbits a scene and makes one ray per pixel."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from meshfix.defaults import DEFAULT_FOV, DEFAULT_VIEW  # noqa: F401 - defined there for the CLI
from meshfix.errors import MeshError

FIT_MARGIN = 0.92
"""The projected bounding box fills this fraction of the image along its tighter side."""

FILE_UP = {".gltf": "y", ".glb": "y", ".obj": "y", ".3mf": "z", ".stl": "z"}
"""The up axis of a file format, where it has one: glTF is +y up and 3MF +z up by their
specifications; STL is z-up by 3D printing's build plate; OBJ has no rule in its spec but its
exporters (Blender, Maya) write +y up by default. PLY and OFF have none."""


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

    def project(self, points):
        """Pixel coordinates and depth of world points (the inverse of :meth:`rays`).

        Parameters
        ----------
        points : (n, 3) float64

        Returns
        -------
        pixels : (n, 2) float64
            (column, row) in pixels from the image's top-left corner; pixel centres are at +0.5.
        depth : (n,) float64
            Distance along ``forward``; points behind the eye have depth <= 0.
        """
        rel = np.asarray(points, dtype=np.float64).reshape(-1, 3) - self.eye
        depth = rel @ self.forward
        tan = np.tan(np.radians(self.fov) / 2)
        with np.errstate(divide="ignore", invalid="ignore"):
            x = (rel @ self.right) / (depth * tan * self.width / self.height)
            y = (rel @ self.up) / (depth * tan)
        pixels = np.column_stack([(x + 1) * self.width / 2, (1 - y) * self.height / 2])
        return pixels, depth


AXES = {"x": 0, "y": 1, "z": 2}


def auto_up(V, path=None) -> str:
    """The world axis to draw up: the file format's convention, else the axis of least extent.

    Parameters
    ----------
    V : (n, 3) float64
        Vertex positions.
    path : str or Path, optional
        The file they came from; its suffix picks the convention in :data:`FILE_UP`.

    Returns
    -------
    {"x", "y", "z"}

    Notes
    -----
    Without a convention the axis of least extent is up: a mesh that is flat along one axis
    (a part on a build plate, a terrain, a plate) most likely lies on that axis, and a camera
    that orbits about it sees its largest face at the default elevation. Ties (a cube) go to z.

    Example
    -------
    >>> auto_up(np.array([[0, 0, 0], [4, 0.5, 3.0]]))
    'y'
    >>> auto_up(np.zeros((1, 3)), "scan.glb")
    'y'
    """
    if path is not None:
        suffix = str(path).lower().rpartition(".")[2]
        if f".{suffix}" in FILE_UP:
            return FILE_UP[f".{suffix}"]
    V = np.asarray(V, dtype=np.float64).reshape(-1, 3)
    if not len(V):
        return "z"
    ext = V.max(axis=0) - V.min(axis=0)
    # z first among (near-)equal extents: ties within 1% go to z, then y
    order = [2, 1, 0]
    best = min(order, key=lambda a: (ext[a] > 1.01 * ext.min(), order.index(a)))
    return "xyz"[best]


def orbit_camera(bounds, *, view=DEFAULT_VIEW, fov=DEFAULT_FOV, size=(800, 600), up="z", points=None) -> Camera:
    """A camera looking at the centre of ``bounds`` from azimuth/elevation ``view``, framing it.

    Parameters
    ----------
    bounds : (2, 3) float64
        Box to frame: the camera stands back along the view direction until its eight
        corners project inside ``FIT_MARGIN`` of the image, centred, so the box fills the frame
        at any ``fov`` (see :func:`_framing_eye`).
    view : (float, float)
        Azimuth about the up axis and elevation above the plane normal to it,
        in degrees.
    fov : float
        Vertical field of view, in (0, 180) degrees. The box is framed at every fov, so the
        fov sets the perspective: a narrow one stands far back (nearly orthographic), a wide
        one close up (near parts large, far parts small).
    size : (int, int)
        Width and height in pixels.
    up : {"x", "y", "z"}
        The world axis that points up in the image (see :func:`auto_up` to choose it).
    points : (n, 3) float64, optional
        Frame these points (a mesh's vertices) instead of the box's corners: a tighter fit,
        centred on their projection.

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
    forward = -back
    world_up = np.eye(3)[w_ax] if abs(np.cos(el)) > 1e-6 else np.eye(3)[u_ax]
    right = np.cross(forward, world_up)
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    frame = None if points is None else np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if frame is None or not len(frame):
        frame = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    eye = _framing_eye(frame - center, forward, right, up, np.tan(np.radians(fov) / 2), w / h, radius) + center
    return Camera(eye=eye, forward=forward, right=right, up=up, fov=float(fov), width=w, height=h)


def _framing_eye(rel, forward, right, up, ty, aspect, radius) -> np.ndarray:
    """The eye, relative to the target, closest to ``rel`` (n, 3) whose view frames them all, centred.

    In the camera's frame a point p is at depth z = p·forward and across at x = p·right; with
    k = FIT_MARGIN·tan(half-angle), it is inside the margin when |x − ex| ≤ k·(z − ez), that is
    k·ez − ex ≤ min(k·z − x) = A and k·ez + ex ≤ min(k·z + x) = B. The eye nearest the points with
    both sides tight is ez = (A + B) / 2k, ex = (B − A) / 2: the projection just fills the margin
    and is centred. The same holds along up; the eye takes the farther of the two depths (where
    the other direction has room to spare, still centred), so the tighter direction fills the
    margin and every point projects inside it.
    """
    z = rel @ forward
    eye = np.zeros(3)
    depths = []
    for axis, k in ((right, FIT_MARGIN * ty * aspect), (up, FIT_MARGIN * ty)):
        x = rel @ axis
        A, B = np.min(k * z - x), np.min(k * z + x)
        eye += 0.5 * (B - A) * axis
        depths.append(0.5 * (A + B) / k)
    # every point is in front of the eye (so the eye is outside their convex hull)
    ez = min(*depths, z.min() - 1e-3 * radius)
    return eye + ez * forward

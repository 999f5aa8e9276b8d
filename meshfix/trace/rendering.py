"""Render traced hits: normal shading, fills in their own colour, PNG out.

A mesh is rendered as the w > 1/2 surface that repair will produce (faces
and fill surfaces over holes, found by :func:`meshfix.trace.trace_mesh`); a
harmonic function as its level set (:func:`meshfix.trace.harnack_trace`).
"""

from __future__ import annotations

import io
import time
from dataclasses import dataclass

import numpy as np

from meshfix.errors import MeshError
from meshfix.trace.camera import Camera
from meshfix.trace.harnack import (
    DEFAULT_EPSILON,
    DEFAULT_MAX_STEPS,
    KIND_FILL,
    Hits,
    harnack_trace,
)
from meshfix.trace.mesh_trace import MESH_EPSILON, trace_mesh
from meshfix.trace.render_budget import check_render_budget

BACKGROUND = (238, 238, 242)
FACE_COLOR = (0.72, 0.76, 0.84)
FILL_COLOR = (1.00, 0.52, 0.12)
"""Fill surfaces (what repair will add) when highlighted: orange against blue-grey faces."""
BACK_COLOR = (0.55, 0.80, 0.62)
"""Level sets of functions: the side facing against the gradient gets this colour."""
AMBIENT = 0.28


@dataclass(frozen=True)
class Rendering:
    """A rendered image with its depth and the hits behind it.

    Attributes
    ----------
    image : (h, w, 3) uint8
    depth : (h, w) float64
        Distance along each pixel's ray; inf for the background.
    hits : Hits
        One per pixel, row-major from the top-left.
    seconds : float
        Wall time of the tracing.
    """

    image: np.ndarray
    depth: np.ndarray
    hits: Hits
    seconds: float

    def summary(self) -> dict:
        """Fractions of pixels hit and filled, mean/max steps, and time, as plain numbers."""
        s = self.hits.summary()
        s["seconds"] = round(self.seconds, 3)
        s["size"] = [int(self.image.shape[1]), int(self.image.shape[0])]
        return s


def shade(hits: Hits, camera: Camera, *, highlight_fills: bool = True,
          color=FACE_COLOR, colors=None) -> np.ndarray:
    """Shade hits with a headlight and a key light; two-sided, fills optionally orange.

    Parameters
    ----------
    hits : Hits
        One hit per pixel of ``camera`` (row-major).
    camera : Camera
    highlight_fills : bool
        Draw ``KIND_FILL`` hits in ``FILL_COLOR``.
    colors : (k, 3) float64, optional
        Each hit's own base colour (a texture's), used where finite instead of ``color``.

    Returns
    -------
    image : (h, w, 3) uint8
    """
    h, w = camera.height, camera.width
    if len(hits) != h * w:
        raise MeshError(f"hits has {len(hits)} rays but the camera has {h * w} pixels")
    _, directions = camera.rays()
    img = np.empty((h * w, 3))
    img[:] = np.asarray(BACKGROUND) / 255.0
    hit = hits.hit
    if hit.any():
        N = np.nan_to_num(hits.normal[hit])
        facing = np.einsum("ij,ij->i", N, -directions[hit])
        key = camera.up * 0.6 + camera.right * 0.4 - camera.forward * 0.7
        key /= np.linalg.norm(key)
        lam = 0.55 * np.abs(facing) + 0.35 * np.abs(N @ key)
        base = np.tile(np.asarray(color, dtype=np.float64), (int(hit.sum()), 1))
        if colors is not None:
            own = np.asarray(colors, dtype=np.float64)[hit]
            mine = np.isfinite(own).all(axis=1)
            base[mine] = own[mine]
        if highlight_fills:
            base[hits.kind[hit] == KIND_FILL] = FILL_COLOR
        img[hit] = base * (AMBIENT + (1 - AMBIENT) * np.clip(lam, 0, 1))[:, None]
    return (np.clip(img, 0, 1) * 255 + 0.5).astype(np.uint8).reshape(h, w, 3)


def _shade_level_set(hits, camera):
    """Front (along the gradient) in FACE_COLOR, back side in BACK_COLOR."""
    _, directions = camera.rays()
    front = np.einsum("ij,ij->i", np.nan_to_num(hits.normal), -directions) >= 0
    a = shade(hits, camera, highlight_fills=False, color=FACE_COLOR).reshape(-1, 3)
    b = shade(hits, camera, highlight_fills=False, color=BACK_COLOR).reshape(-1, 3)
    return np.where(front[:, None], a, b).reshape(camera.height, camera.width, 3)


def render_mesh(V, F, camera: Camera, *, highlight_fills: bool = True, epsilon=MESH_EPSILON,
                max_steps=DEFAULT_MAX_STEPS, far_field="auto", progress=None, texture=None,
                texture_source=None) -> Rendering:
    """Render the w > 1/2 surface of a (possibly broken) mesh.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
        Oriented faces (see :func:`meshfix.winding.orient.orient`).
    camera : Camera
    highlight_fills : bool
    far_field : bool or "auto"
        Certify the fill march's steps from the tree over the singular edges
        (:class:`meshfix.trace.MeshTracer`); False sums every edge at every step; "auto" (the
        default) from :data:`meshfix.trace.march_kernel.TREE_MIN_LOOPS` loops on.
    progress : callable, optional
        ``progress("trace", done, total)``.
    texture : Texture, optional
        Colours the face hits by their UVs (:mod:`meshfix.trace.texture`); fill surfaces and
        untextured faces keep the usual colour.
    texture_source : (m,) int64, optional
        The face of ``texture`` each face of ``F`` is, or is part of (default: face ``i`` is
        texture face ``i``); -1 for none.

    Returns
    -------
    Rendering

    Example
    -------
    >>> from meshfix import synthetic
    >>> from meshfix.trace.camera import orbit_camera
    >>> V, F = synthetic.remove_faces(*synthetic.icosphere(3), [[0, 0, 1]], 0.3)
    >>> r = render_mesh(V, F, orbit_camera([V.min(0), V.max(0)], size=(32, 24)))
    >>> r.image.shape
    (24, 32, 3)
    """
    check_render_budget(camera.width, camera.height, max_steps)
    origins, directions = camera.rays()
    t0 = time.perf_counter()
    hits = trace_mesh(V, F, origins, directions, epsilon=epsilon, max_steps=max_steps, far_field=far_field,
                      progress=progress)
    colors = None
    if texture is not None:
        from meshfix.trace.texture import hit_faces

        source = np.arange(len(F)) if texture_source is None else np.asarray(texture_source, dtype=np.int64)
        if source.shape != (len(F),):
            raise MeshError(f"texture_source must have one entry per face of F ({len(F)}), got {source.shape}")
        face = hit_faces(V, F, hits, origins, directions)
        colors = texture.sample(np.where(face >= 0, source[face], -1), hits.position)
    dt = time.perf_counter() - t0
    img = shade(hits, camera, highlight_fills=highlight_fills, colors=colors)
    return Rendering(image=img, depth=hits.t.reshape(camera.height, camera.width), hits=hits,
                     seconds=dt)


def render_function(fn, camera: Camera, *, level=None, epsilon=DEFAULT_EPSILON,
                    max_steps=DEFAULT_MAX_STEPS, progress=None) -> Rendering:
    """Render a level set of a harmonic function by Harnack tracing.

    Parameters
    ----------
    fn : HarmonicFunction
    camera : Camera
    level : float, optional
        Default ``fn.level``.

    Returns
    -------
    Rendering
    """
    check_render_budget(camera.width, camera.height, max_steps)
    origins, directions = camera.rays()
    t0 = time.perf_counter()
    hits = harnack_trace(fn, origins, directions, level=level, epsilon=epsilon, max_steps=max_steps,
                         progress=progress)
    dt = time.perf_counter() - t0
    return Rendering(image=_shade_level_set(hits, camera),
                     depth=hits.t.reshape(camera.height, camera.width), hits=hits, seconds=dt)


def render(scene, camera: Camera, **kwargs) -> Rendering:
    """Render a mesh ``(V, F)`` (or a :class:`meshfix.Mesh`) or a harmonic function.

    Keyword arguments go to :func:`render_mesh` or :func:`render_function`.
    """
    if hasattr(scene, "V") and hasattr(scene, "F"):
        return render_mesh(scene.V, scene.F, camera, **kwargs)
    if isinstance(scene, tuple) and len(scene) == 2:
        return render_mesh(scene[0], scene[1], camera, **kwargs)
    return render_function(scene, camera, **kwargs)


def png_bytes(image) -> bytes:
    """Encode an (h, w, 3) uint8 image as PNG."""
    from PIL import Image

    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise MeshError(f"image must be (h, w, 3) uint8, got {image.shape} {image.dtype}")
    buf = io.BytesIO()
    Image.fromarray(image, "RGB").save(buf, format="PNG")
    return buf.getvalue()


def write_png(path, image) -> None:
    """Write an image as PNG atomically (temporary file, then rename)."""
    from meshfix.io import atomic_write_bytes

    atomic_write_bytes(path, png_bytes(image))

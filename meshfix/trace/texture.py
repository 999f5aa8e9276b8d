"""Texture lookup for rendered face hits: which input face a pixel's ray hit, where in it, and the
texel its interpolated UV falls on.

A face hit of :func:`meshfix.trace.trace_mesh` gives a position on the surface. The ray is cast
again through Embree in a thin interval around that distance, which names the face; the hit's
barycentric coordinates in that face's *source* face (the textured face it is, or is part of:
a face split at a T-junction or flipped by orientation keeps its source's UVs) interpolate the
source's three corner UVs, and the image is sampled at the nearest texel (UVs wrap, ``v = 0`` is
the bottom row, as in OBJ and the PLY and glTF conventions meshfix reads).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from meshfix.errors import MeshError

CHECKER_SQUARES = 8
"""Squares along each side of :func:`checker_image`."""


@dataclass(frozen=True, eq=False)
class Texture:
    """Textured faces: their corners' positions and UVs, and the image each one samples.

    Attributes
    ----------
    corners : (m, 3, 3) float64
        The positions of each textured face's corners.
    uv : (m, 3, 2) float64
        Their UVs; a face with NaN UVs is untextured.
    images : tuple of (h, w, 3) float64 arrays
        RGB in [0, 1].
    face_image : (m,) int64
        The image of each face, -1 for none.
    """

    corners: np.ndarray
    uv: np.ndarray
    images: tuple = ()
    face_image: np.ndarray = field(default=None)

    def __post_init__(self):
        corners = np.asarray(self.corners, dtype=np.float64)
        uv = np.asarray(self.uv, dtype=np.float64)
        m = len(corners)
        if corners.shape != (m, 3, 3) or uv.shape != (m, 3, 2):
            raise MeshError(f"a texture needs (m, 3, 3) corners and (m, 3, 2) UVs, got {corners.shape} and {uv.shape}")
        images = tuple(np.asarray(im, dtype=np.float64) for im in self.images)
        for im in images:
            if im.ndim != 3 or im.shape[2] != 3 or im.shape[0] < 1 or im.shape[1] < 1:
                raise MeshError(f"a texture image must be (h, w, 3), got {im.shape}")
        face_image = (np.zeros(m, dtype=np.int64) if self.face_image is None
                      else np.asarray(self.face_image, dtype=np.int64))
        if face_image.shape != (m,) or (m and (face_image.min() < -1 or face_image.max() >= len(images))):
            raise MeshError(f"face_image must be (m,) indices into the {len(images)} images or -1")
        object.__setattr__(self, "corners", corners)
        object.__setattr__(self, "uv", uv)
        object.__setattr__(self, "images", images)
        object.__setattr__(self, "face_image", face_image)

    def sample(self, face, point) -> np.ndarray:
        """The texel colour (k, 3) at points on textured faces (NaN where the face has no image or
        UVs, or ``face`` is -1)."""
        face = np.asarray(face, dtype=np.int64)
        point = np.asarray(point, dtype=np.float64).reshape(-1, 3)
        out = np.full((len(face), 3), np.nan)
        ok = face >= 0
        ok[ok] = self.face_image[face[ok]] >= 0
        ok[ok] = np.isfinite(self.uv[face[ok]]).all(axis=(1, 2))
        idx = np.flatnonzero(ok)
        if not len(idx):
            return out
        f = face[idx]
        bary = barycentric(self.corners[f], point[idx])  # (k, 3)
        uv = np.einsum("kj,kjw->kw", bary, self.uv[f])
        for i, im in enumerate(self.images):
            sel = self.face_image[f] == i
            if sel.any():
                out[idx[sel]] = texel(im, uv[sel])
        return out


def barycentric(T, P) -> np.ndarray:
    """(k, 3) barycentric coordinates of points ``P`` (k, 3) projected on triangles ``T`` (k, 3, 3)."""
    a, b, c = T[:, 0], T[:, 1], T[:, 2]
    e1, e2, d = b - a, c - a, P - a
    d11, d12, d22 = (e1 * e1).sum(1), (e1 * e2).sum(1), (e2 * e2).sum(1)
    p1, p2 = (d * e1).sum(1), (d * e2).sum(1)
    den = d11 * d22 - d12 * d12
    den = np.where(den != 0, den, 1.0)
    v = (d22 * p1 - d12 * p2) / den
    w = (d11 * p2 - d12 * p1) / den
    return np.stack([1.0 - v - w, v, w], axis=1)


def texel(image: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """The nearest texel of an (h, w, 3) image at each UV (k, 2); UVs wrap, v = 0 is the bottom row."""
    h, w = image.shape[:2]
    u = np.mod(uv[:, 0], 1.0)
    v = np.mod(uv[:, 1], 1.0)
    col = np.minimum((u * w).astype(np.int64), w - 1)
    row = np.minimum(((1.0 - v) * h).astype(np.int64), h - 1)
    return image[row, col]


def checker_image(size: int = 512, squares: int = CHECKER_SQUARES) -> np.ndarray:
    """A checker to show UVs: (size, size, 3) float64, light squares off-white, dark ones coloured by
    where they are in UV space (red grows with u, green with v), so that a flipped or shifted
    chart shows."""
    i = (np.arange(size) * squares) // size  # (size,) square of each texel row/column
    u = (np.arange(size) + 0.5) / size
    v = 1.0 - u  # row 0 is the top: v = 1
    dark = (i[:, None] + i[None, :]) % 2 == 1
    img = np.empty((size, size, 3))
    img[:] = (0.95, 0.94, 0.90)
    U, Vv = np.broadcast_to(u[None, :], (size, size)), np.broadcast_to(v[:, None], (size, size))
    img[dark, 0] = 0.15 + 0.8 * U[dark]
    img[dark, 1] = 0.15 + 0.8 * Vv[dark]
    img[dark, 2] = 0.35
    return img


def load_image(path) -> np.ndarray:
    """An image file as (h, w, 3) float64 RGB in [0, 1]."""
    from PIL import Image

    with Image.open(path) as im:
        return np.asarray(im.convert("RGB"), dtype=np.float64) / 255.0


def hit_faces(V, F, hits, origins, directions) -> np.ndarray:
    """The face of ``F`` each face hit lies on (-1 for fills and misses): each hit's ray cast again
    through Embree in a thin interval around its distance."""
    from meshfix.trace.embree import FaceScene, weld_positions
    from meshfix.trace.harnack import KIND_FACE

    out = np.full(len(hits), -1, dtype=np.int64)
    sel = np.flatnonzero(hits.kind == KIND_FACE)
    if not len(sel) or not len(F):
        return out
    scene = FaceScene(V, F)
    eps = 1e-6 * scene.scale
    t = hits.t[sel]
    _, face = scene.first_hit(origins[sel], directions[sel], tmin=t - eps, tmax=t + eps)
    # scene faces are F's faces welded and merged: match them by their sorted corners
    _, Fw = weld_positions(V, F)
    _, keys = np.unique(np.vstack([np.sort(Fw, axis=1), np.sort(scene.F, axis=1)]), axis=0, return_inverse=True)
    keys = keys.reshape(-1)
    key_f, key_s = keys[:len(Fw)], keys[len(Fw):]
    first = np.full(int(keys.max()) + 1, -1, dtype=np.int64)
    first[key_f[::-1]] = np.arange(len(Fw))[::-1]  # the first face of F with each key
    of_scene = first[key_s]  # (u,) a face of F for each scene face
    ok = face >= 0
    out[sel[ok]] = of_scene[face[ok]]
    return out


def mesh_texture(V, F, attrs, mode: str = "auto") -> Texture | None:
    """The texture of a mesh read with its attributes, for :func:`meshfix.trace.render_mesh`.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
        The mesh as read (``read_mesh``): face ``f`` is face ``f`` of ``attrs``.
    attrs : meshfix.attributes.Attributes
    mode : str
        ``"auto"``: each material's ``map_Kd`` image (a file that can be read, or one embedded in
        a GLB), None when no face has UVs and such an image; ``"checker"`` (or ``"checker:N"``,
        N squares a side): :func:`checker_image` on every face with UVs; else the path of an image to map on every face with UVs.

    Returns
    -------
    Texture or None

    Raises
    ------
    MeshError
        For ``"checker"`` or an image path when the mesh has no UVs, or an image that cannot be read.
    """
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    if attrs.uv is None:
        if mode == "auto":
            return None
        raise MeshError(f"{attrs.source or 'the mesh'}: has no UVs (OBJ vt, PLY texture coordinates, glTF "
                        "TEXCOORD_0) to map a texture through")
    if mode != "auto":
        kind, _, arg = mode.partition(":")
        if kind == "checker":
            try:
                squares = int(arg) if arg else CHECKER_SQUARES
            except ValueError:
                squares = 0
            if not 1 <= squares <= 256:
                raise MeshError(f"--texture checker:N needs 1 <= N <= 256 squares a side, got {mode!r}")
            image = checker_image(max(512, 8 * squares), squares)
        else:
            try:
                image = load_image(mode)
            except (OSError, ValueError) as exc:
                raise MeshError(f"{mode}: cannot read the texture image ({exc})") from None
        return Texture(V[F], attrs.uv, (image,), np.zeros(len(F), dtype=np.int64))
    images, of_material = [], {}
    for i, mat in enumerate(attrs.materials):
        try:
            if "map_Kd" in mat.images:
                import io

                images.append(load_image(io.BytesIO(mat.images["map_Kd"])))
            elif "map_Kd" in mat.textures:
                images.append(load_image(mat.textures["map_Kd"]))
            else:
                continue
        except (OSError, ValueError):  # a texture that cannot be read: that material is shaded as usual
            continue
        of_material[i] = len(images) - 1
    if not images or attrs.material is None:
        return None
    lookup = np.full(len(attrs.materials) + 1, -1, dtype=np.int64)
    for i, j in of_material.items():
        lookup[i + 1] = j
    return Texture(V[F], attrs.uv, tuple(images), lookup[attrs.material + 1])

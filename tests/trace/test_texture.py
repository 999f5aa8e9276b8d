"""Texture lookup in renders: a face hit samples the texel its interpolated UV falls on."""

from __future__ import annotations

import numpy as np
import pytest

from meshfix import synthetic
from meshfix.attributes import Attributes
from meshfix.cli import main
from meshfix.errors import MeshError
from meshfix.trace import KIND_FACE, Texture, mesh_texture, orbit_camera, render_mesh
from meshfix.trace.rendering import FACE_COLOR
from meshfix.trace.texture import barycentric, checker_image, texel

IMAGE = np.array([[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
                  [[1.0, 1.0, 0.0], [0.0, 1.0, 1.0], [1.0, 0.0, 1.0]]])
"""2 rows x 3 columns of distinct texels; row 0 is the top (v in [0.5, 1))."""


def _top_textured_cube():
    """The unit cube, its top (z = 0.5) faces with uv = (x + 0.5, y + 0.5), the others untextured."""
    V, F = synthetic.cube()
    P = V[F]
    uv = np.full((len(F), 3, 2), np.nan)
    top = (P[:, :, 2] == 0.5).all(axis=1)
    uv[top] = P[top][:, :, :2] + 0.5
    return V, F, uv, top


def test_texture_lookup_gives_the_texel_colour_at_each_pixel():
    """Looking down on the textured top: every pixel that hits it is its texel's colour times the
    same light as the untextured render (to the 8-bit rounding), and the texel is the one under the
    hit point's (x, y); three known pixels land on three different texels."""
    V, F, uv, top = _top_textured_cube()
    cam = orbit_camera(np.stack([V.min(0), V.max(0)]), view=(0.0, 90.0), size=(60, 60), fov=20.0)
    tex = Texture(V[F], uv, (IMAGE,))
    plain = render_mesh(V, F, cam, highlight_fills=False)
    r = render_mesh(V, F, cam, highlight_fills=False, texture=tex)
    hit = (r.hits.kind == KIND_FACE) & np.isclose(r.hits.position[:, 2], 0.5)
    assert hit.sum() > 1000
    p = r.hits.position[hit]
    expected = IMAGE[np.minimum(((1 - (p[:, 1] + 0.5)) * 2).astype(int), 1),
                     np.minimum(((p[:, 0] + 0.5) * 3).astype(int), 2)]
    light = plain.image.reshape(-1, 3)[hit] / (np.asarray(FACE_COLOR) * 255)  # (k, 3), equal channels
    got = r.image.reshape(-1, 3)[hit].astype(float)
    assert np.abs(got - expected * light * 255).max() <= 1.5
    assert len(np.unique(expected, axis=0)) == 6  # every texel shows
    # known points: the pixel whose hit is nearest to the middle of each texel has that texel's hue
    idx = np.flatnonzero(hit)
    for (row, col) in np.ndindex(2, 3):
        centre = np.array([(col + 0.5) / 3 - 0.5, (1 - (row + 0.5) / 2) - 0.5, 0.5])  # uv - 0.5
        i = idx[np.argmin(np.linalg.norm(p - centre, axis=1))]
        c = r.image.reshape(-1, 3)[i].astype(float)
        assert np.array_equal(c > 0.5 * c.max(), IMAGE[row, col] > 0.5), (row, col, c)


def test_untextured_faces_and_no_texture_render_as_before():
    """The sides (NaN UVs) keep the usual colour; without a texture nothing changes."""
    V, F, uv, _ = _top_textured_cube()
    cam = orbit_camera(np.stack([V.min(0), V.max(0)]), view=(30.0, 20.0), size=(40, 30))
    plain = render_mesh(V, F, cam)
    r = render_mesh(V, F, cam, texture=Texture(V[F], uv, (IMAGE,)))
    side = (r.hits.kind == KIND_FACE) & ~np.isclose(r.hits.position[:, 2], 0.5)
    assert side.sum() > 100
    assert np.array_equal(r.image.reshape(-1, 3)[side], plain.image.reshape(-1, 3)[side])


def test_barycentric_and_texel_conventions():
    T = np.array([[[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]])
    assert np.allclose(barycentric(T, np.array([[0.25, 0.5, 0.0]])), [[0.25, 0.25, 0.5]])
    assert texel(IMAGE, np.array([[0.1, 0.9]])).tolist() == [[1.0, 0.0, 0.0]]  # v near 1: top row
    assert texel(IMAGE, np.array([[1.1, -0.6]])).tolist() == [[1.0, 1.0, 0.0]]  # wraps: (0.1, 0.4)
    img = checker_image(64, 8)
    assert img.shape == (64, 64, 3) and not np.array_equal(img[0, 0], img[0, 8])


def test_mesh_texture_modes(tmp_path):
    V, F = synthetic.cube()
    with pytest.raises(MeshError, match="has no UVs"):
        mesh_texture(V, F, Attributes(len(F)), "checker")
    assert mesh_texture(V, F, Attributes(len(F)), "auto") is None
    uv = np.random.default_rng(0).random((len(F), 3, 2))
    assert mesh_texture(V, F, Attributes(len(F), uv=uv), "checker:16").images[0].shape == (512, 512, 3)
    with pytest.raises(MeshError, match="checker:N"):
        mesh_texture(V, F, Attributes(len(F), uv=uv), "checker:0")
    with pytest.raises(MeshError, match="cannot read the texture image"):
        mesh_texture(V, F, Attributes(len(F), uv=uv), str(tmp_path / "missing.png"))


def test_render_cli_auto_uses_map_kd_and_notes_a_missing_one(tmp_path, rng, capsys):
    """--texture auto colours the faces of the material whose map_Kd can be read; with the image
    gone it says so and renders as without --texture."""
    from PIL import Image

    from tests.attributes._files import write_textured_obj

    parts = write_textured_obj(tmp_path, rng)
    args = ["render", str(parts["path"]), "--size", "48x36", "-q"]
    assert main([*args, "-o", str(tmp_path / "plain.png")]) == 0
    assert main([*args, "-o", str(tmp_path / "auto.png"), "--texture", "auto"]) == 0
    plain, auto = (np.asarray(Image.open(tmp_path / n)) for n in ("plain.png", "auto.png"))
    assert (plain != auto).any()
    parts["texture"].unlink()
    assert main(["render", str(parts["path"]), "--size", "48x36", "-o", str(tmp_path / "gone.png"),
                 "--texture", "auto"]) == 0
    assert "no texture image that can be read" in capsys.readouterr().err
    assert np.array_equal(np.asarray(Image.open(tmp_path / "gone.png")), plain)


def test_orientation_flips_keep_each_face_its_uvs(tmp_path):
    """An inside-out cube (every face's corners, with their UVs, in reverse order) renders through
    the orientation's face map exactly as the outward one: the hit's UV comes from its source face."""
    from PIL import Image

    V, F, uv, _ = _top_textured_cube()
    uv = np.where(np.isnan(uv), 0.25, uv)  # every face textured: the sides sample one texel

    def write(path, F, uv):
        lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in V.tolist()]
        lines += [f"vt {u!r} {v!r}" for u, v in uv.reshape(-1, 2).tolist()]
        lines += ["f " + " ".join(f"{F[f, j] + 1}/{3 * f + j + 1}" for j in range(3)) for f in range(len(F))]
        path.write_text("\n".join(lines) + "\n")

    write(tmp_path / "out.obj", F, uv)
    write(tmp_path / "in.obj", F[:, ::-1], uv[:, ::-1])
    from meshfix.winding.orient import orient

    assert orient(V, F[:, ::-1]).report["flipped_faces"] == len(F)  # the render flips every face back
    for name in ("out", "in"):
        assert main(["render", str(tmp_path / f"{name}.obj"), "-o", str(tmp_path / f"{name}.png"), "--size",
                     "40x30", "--texture", "checker:4", "-q"]) == 0
    a, b = (np.asarray(Image.open(tmp_path / f"{n}.png")) for n in ("out", "in"))
    assert np.array_equal(a, b)
    assert len(np.unique(a.reshape(-1, 3), axis=0)) > 10  # textured, not flat

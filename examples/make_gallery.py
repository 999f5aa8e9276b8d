"""Render the README's gallery: one small image for each family of level sets that meshfix draws.

Every image goes through the public library (``meshfix`` and ``meshfix.trace``), not
the command line: the same functions that ``meshfix render`` calls. Run from the
repository's root::

    python examples/make_gallery.py            # writes docs/gallery/*.png
    python examples/make_gallery.py --size 160x120 -o /tmp/gallery

It takes about two and a half minutes of CPU at the default 320x240 (most of it in the
dipole sum, where each step sums over all 456 points, and in the spherical and
hyperspherical harmonics, whose rays near critical points converge slowly) and
prints each image's time, hit fraction and size. Loops and points are drawn over the
image where the surface does not hide them, and each image has its colour key.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import meshfix
from meshfix import synthetic
from meshfix.trace.rendering import BACK_COLOR, FACE_COLOR, FILL_COLOR
from meshfix.trace import (
    DipoleSum,
    Gyroid,
    HypersphericalHarmonic,
    SphericalHarmonic,
    orbit_camera,
    polygon_solid_angle,
    render_function,
    render_mesh,
    riemann_surface,
    write_png,
)

HERE = Path(__file__).resolve().parent
MAX_STEPS = 2000
"""As ``meshfix render``: the few rays that run out near critical points are background."""
HARMONIC_MAX_STEPS = 20000
"""The (hyper)spherical harmonics' nodal surfaces cross at critical points, where rays crawl;
the library default lets nearly all of them arrive."""


CURVE_COLOR = (40, 40, 48)
"""Loops and points drawn over the image where they are visible (not behind the surface)."""


def _visible(cam, r, P, slack=0.02):
    """Pixel (col, row) of the points of ``P`` (n, 3) that are in the image and not behind the surface."""
    px, depth = cam.project(P)
    dist = np.linalg.norm(P - cam.eye, axis=1)
    c, rr = np.floor(px[:, 0]).astype(int), np.floor(px[:, 1]).astype(int)
    ok = (depth > 0) & (c >= 0) & (c < cam.width) & (rr >= 0) & (rr < cam.height)
    front = np.zeros(len(P), bool)
    scale = slack * np.linalg.norm(cam.eye)
    front[ok] = dist[ok] <= r.depth[rr[ok], c[ok]] + scale
    return c[front], rr[front]


def draw_loops(cam, r, loops):
    """Draw closed polylines (each (k, 3)) 2 pixels wide over ``r.image`` where the surface does not hide them."""
    for loop in loops:
        a, b = loop, np.roll(loop, -1, axis=0)
        t = np.linspace(0, 1, 24)[:, None, None]
        P = (a[None] * (1 - t) + b[None] * t).reshape(-1, 3)  # 24 samples per edge
        _dots(r, *_visible(cam, r, P))


def draw_points(cam, r, P):
    """Draw points (n, 3) as 2x2 dots over ``r.image`` where the surface does not hide them."""
    _dots(r, *_visible(cam, r, P))


def _dots(r, c, rr):
    h, w = r.image.shape[:2]
    for dc in (0, 1):
        for dr in (0, 1):
            r.image[np.clip(rr + dr, 0, h - 1), np.clip(c + dc, 0, w - 1)] = CURVE_COLOR


def key(r, labels):
    """A two-swatch key in the bottom-left corner: ``labels`` is ((rgb 0-1, text), ...)."""
    from PIL import Image, ImageDraw

    img = Image.fromarray(r.image)
    d = ImageDraw.Draw(img)
    h = img.height
    y = h - 6 - 12 * len(labels)
    for color, text in labels:
        d.rectangle([5, y + 1, 13, y + 9], fill=tuple(int(255 * v) for v in color), outline=CURVE_COLOR)
        d.text((17, y - 1), text, fill=CURVE_COLOR)
        y += 12
    r.image[:] = np.asarray(img)


LEVEL_KEY = ((FACE_COLOR, "side where f > level"), (BACK_COLOR, "side where f < level"))


def _repaired_mesh(size):
    """The solid angle of a broken mesh: faces by Embree, the fills over its holes (orange) by Harnack."""
    mesh = meshfix.read_mesh(HERE / "torus_holes.obj")
    F = meshfix.orient(mesh.V, mesh.F).F
    cam = orbit_camera(np.stack([mesh.V.min(0), mesh.V.max(0)]), view=(30, 35), size=size, points=mesh.V)
    return render_mesh(mesh.V, F, cam, highlight_fills=True, max_steps=MAX_STEPS)


def _nonplanar_polygon(size):
    """The solid angle of one nonplanar loop: its 2π level set spans it (a saddle-like sheet)."""
    th = np.linspace(0, 2 * np.pi, 120, endpoint=False)
    loop = np.stack([np.cos(th), np.sin(th), 0.45 * np.sin(3 * th)], axis=1)
    fn = polygon_solid_angle([loop])
    cam = orbit_camera(fn.bounds, view=(25, 30), size=size)
    r = render_function(fn, cam, max_steps=MAX_STEPS)
    draw_loops(cam, r, [loop])
    return r


def _grid_shell(size):
    """Many loops: the panels of a 6×6 grid shell on a dome, each its own nonplanar quad."""
    n = 6
    u = np.linspace(-1, 1, n + 1)
    loops = []
    for i in range(n):
        for j in range(n):
            c = np.array([[u[i], u[j]], [u[i + 1], u[j]], [u[i + 1], u[j + 1]], [u[i], u[j + 1]]])
            c = c.mean(0) + 0.82 * (c - c.mean(0))  # the panels do not touch
            z = 0.7 * (1 - 0.5 * (c[:, 0] ** 2 + c[:, 1] ** 2)) + 0.12 * np.sin(4 * c[:, 0]) * np.cos(3 * c[:, 1])
            loops.append(np.column_stack([c, z]))
    fn = polygon_solid_angle(loops)
    cam = orbit_camera(fn.bounds, view=(30, 40), size=size)
    r = render_function(fn, cam, max_steps=MAX_STEPS)
    draw_loops(cam, r, loops)
    return r


def _dipoles(size):
    """Surface reconstruction from oriented points (Barill et al. 2018): the holey torus's face samples."""
    V, F = synthetic.torus(n_major=22, n_minor=11)
    V, F = synthetic.remove_faces(V, F, [[1.0, 0.0, 0.35], [-0.7, 0.7, 0.0]], 0.35)
    T = V[F]
    N = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
    fn = DipoleSum(T.mean(1), N, 0.5 * np.linalg.norm(N, axis=1))
    cam = orbit_camera(fn.bounds, view=(30, 35), size=size)
    r = render_function(fn, cam, max_steps=MAX_STEPS)
    draw_points(cam, r, T.mean(1))
    return r


def _helicoid(size):
    """Riemann surface of log: z = Im log(x + iy), the helicoid (angle-valued, period 2π)."""
    fn = riemann_surface("log", part="im", radius=3.0, zrange=(-1.5 * np.pi, 1.5 * np.pi))
    cam = orbit_camera(fn.bounds, view=(20, 40), size=size)
    return render_function(fn, cam, max_steps=MAX_STEPS)


def _cube_root(size):
    """Riemann surface of the cube root: z = Re (x + iy)^(1/3), three sheets around the branch line."""
    fn = riemann_surface("root", n=3, part="re")
    cam = orbit_camera(fn.bounds, view=(-60, 25), size=size)
    return render_function(fn, cam, max_steps=MAX_STEPS)


def _spherical(size):
    """The nodal surfaces of the spherical harmonic r^4·Y_4,2 inside the unit ball."""
    fn = SphericalHarmonic(4, 2)
    cam = orbit_camera(fn.bounds, view=(30, 25), size=size)
    return render_function(fn, cam, max_steps=HARMONIC_MAX_STEPS)


def _hyperspherical(size):
    """H_4,2,2 = Re((x + iy)²(z + iw)²) of R^4 sliced at w = 0.4, traced with the 4D step.

    Its zero set is |z₁|²|z₂|²·cos(2·arg z₁ + 2·arg z₂) = 0: with w ≠ 0, arg(z + iw) turns by π as
    z goes through the slice, so the four half-planes of cos(2·arg z₁) = 0 twist by 90° from bottom
    to top. At w = 0 the same function is (x² − y²)·z², whose zero set is the planes x = ±y and z = 0:
    the twist is the fourth dimension's, and no spherical harmonic's nodal set looks like it.
    """
    fn = HypersphericalHarmonic(4, 2, 2, w=0.4)
    cam = orbit_camera(fn.bounds, view=(30, 25), size=size)
    return render_function(fn, cam, max_steps=HARMONIC_MAX_STEPS)


def _gyroid(size):
    """The gyroid as the w = 0 slice of g(x)·cosh(√2·w), harmonic in R^4."""
    fn = Gyroid(half_size=np.pi)
    cam = orbit_camera(fn.bounds, view=(30, 25), size=size)
    return render_function(fn, cam, max_steps=MAX_STEPS)


GALLERY = {
    "repaired_mesh": _repaired_mesh,
    "nonplanar_polygon": _nonplanar_polygon,
    "grid_shell": _grid_shell,
    "dipoles": _dipoles,
    "riemann_log": _helicoid,
    "riemann_cube_root": _cube_root,
    "spherical_harmonic": _spherical,
    "hyperspherical_harmonic": _hyperspherical,
    "gyroid": _gyroid,
}
"""Image name -> function(size) returning a :class:`meshfix.trace.Rendering`."""
KEYS = {"repaired_mesh": ((FACE_COLOR, "input faces"), (FILL_COLOR, "fills over holes"))}
"""Each image's colour key (drawn in its bottom-left corner); the level sets use LEVEL_KEY."""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--output", default=str(HERE.parent / "docs" / "gallery"), help="output folder")
    ap.add_argument("--size", default="320x240", help="image size WxH (default %(default)s)")
    ap.add_argument("--only", nargs="*", choices=sorted(GALLERY), help="render only these images")
    args = ap.parse_args(argv)
    w, h = (int(v) for v in args.size.lower().split("x"))
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    t_all = time.perf_counter()
    for name in args.only or GALLERY:
        t0 = time.perf_counter()
        r = GALLERY[name]((w, h))
        key(r, KEYS.get(name, LEVEL_KEY))
        path = out / f"{name}.png"
        write_png(path, r.image)
        s = r.summary()
        print(f"{path}: hit {100 * s['hit_fraction']:.0f}% of pixels, {s['max_steps_misses']} rays out of steps, "
              f"{time.perf_counter() - t0:.1f} s, {path.stat().st_size / 1024:.0f} KB")
    print(f"{time.perf_counter() - t_all:.1f} s in all")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""``meshfix render``: ray-trace the repaired surface of a mesh, or a harmonic function's level set."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np

from meshfix.cli._common import (
    add_quiet,
    add_read_options,
    progress_bar,
    read_input,
    stderr,
    stdout,
)
from meshfix.errors import MeshError
from meshfix.io import atomic_write_bytes
from meshfix.points import read_oriented_points
from meshfix.trace import (
    DipoleSum,
    Gyroid,
    SphericalHarmonic,
    orbit_camera,
    polygon_solid_angle,
    read_loops,
    render_function,
    render_mesh,
    write_png,
)
from meshfix.trace.camera import DEFAULT_FOV, DEFAULT_VIEW
from meshfix.trace.harnack import DEFAULT_EPSILON, DEFAULT_MAX_STEPS, REASONS
from meshfix.trace.mesh_trace import MESH_EPSILON

FUNCTIONS = "polygon:FILE | sph:L,M | points:FILE | gyroid"
RENDER_MAX_STEPS = 2000
"""Fewer steps than the library default: a render stays fast, and the few rays that run out
(near critical points or hole rims) are counted in the summary line."""


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "render",
        help="ray-trace the repaired surface (faces + hole fills) to a PNG",
        description=(
            "Render the w > 1/2 surface of MESH, the surface that 'meshfix repair' produces: "
            "Embree finds the input faces, Harnack tracing (Gillespie et al. 2024) finds the "
            "fill surfaces over holes, and faces inside the solid (duplicates, inner shells) "
            "are passed through. With --function, render a level set of another harmonic "
            f"function instead ({FUNCTIONS})."
        ),
    )
    p.add_argument("mesh", metavar="MESH", nargs="?", help="OBJ, OFF, PLY, STL, GLB/glTF or 3MF file")
    p.add_argument("-o", "--output", required=True, metavar="IMAGE.png", help="output PNG")
    p.add_argument("--function", metavar="SPEC", help=f"render a harmonic function: {FUNCTIONS}")
    p.add_argument("--size", default="800x600", metavar="WxH", help="image size (default 800x600)")
    p.add_argument("--view", default=f"{DEFAULT_VIEW[0]:g},{DEFAULT_VIEW[1]:g}", metavar="AZ,EL",
                   help="azimuth and elevation in degrees (default %(default)s; write "
                        "negative ones as --view=-60,-30)")
    p.add_argument("--up", choices=("x", "y", "z"), default="z", help="world axis up (default z)")
    p.add_argument("--fov", type=float, default=DEFAULT_FOV, metavar="DEG",
                   help="vertical field of view (default %(default)s)")
    p.add_argument("--highlight-fills", action="store_true",
                   help="draw the fill surfaces over holes in orange")
    p.add_argument("--depth", metavar="DEPTH.npy", help="also save the (h, w) float64 depth (inf = miss)")
    p.add_argument("--stats", action="store_true", help="print detailed statistics as JSON")
    p.add_argument("--level", type=float, help="level of --function (default: its own)")
    p.add_argument("--epsilon", type=float, default=None,
                   help=f"tolerance relative to the scene diagonal (default {MESH_EPSILON:g} for "
                        f"meshes, {DEFAULT_EPSILON:g} for functions)")
    p.add_argument("--max-steps", type=int, default=RENDER_MAX_STEPS, metavar="N",
                   help="Harnack steps per ray before it counts as a miss (default %(default)s; "
                        f"the library default is {DEFAULT_MAX_STEPS})")
    p.add_argument("--no-orient", action="store_true",
                   help="skip the orientation pre-pass (render the raw winding number)")
    add_read_options(p, weld=False)
    add_quiet(p)
    p.set_defaults(run=run)


def _parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(s) for s in text.lower().split("x"))
    except ValueError:
        raise MeshError(f"--size must look like 800x600, got {text!r}") from None
    if not (1 <= w <= 16384 and 1 <= h <= 16384):
        raise MeshError(f"--size must be between 1x1 and 16384x16384, got {text!r}")
    return w, h


def _parse_view(text: str) -> tuple[float, float]:
    try:
        az, el = (float(s) for s in text.split(","))
    except ValueError:
        raise MeshError(f"--view must look like AZ,EL in degrees (e.g. 30,20), got {text!r}") from None
    if not (np.isfinite(az) and np.isfinite(el)):
        raise MeshError(f"--view must be finite, got {text!r}")
    return az, el


def _check_output(path: str | None, suffix: str, flag: str) -> Path | None:
    if path is None:
        return None
    p = Path(path)
    if p.suffix.lower() != suffix:
        raise MeshError(f"{p}: {flag} must be a {suffix} file")
    if not p.parent.is_dir():
        raise MeshError(f"{p.parent}: output folder does not exist")
    return p


def parse_function(spec: str):
    """Build a harmonic function from ``polygon:FILE``, ``sph:L,M``, ``points:FILE`` or ``gyroid``."""
    kind, _, arg = spec.partition(":")
    kind = kind.strip().lower()
    if kind == "gyroid" and not arg:
        return Gyroid()
    if kind == "sph":
        try:
            degree, order = (int(s) for s in arg.split(","))
        except ValueError:
            raise MeshError(f"--function sph needs integers L,M (e.g. sph:4,2), got {spec!r}") from None
        return SphericalHarmonic(degree, order)
    if kind == "polygon" and arg:
        return polygon_solid_angle(read_loops(arg))
    if kind == "points" and arg:
        return DipoleSum(*read_oriented_points(arg))
    raise MeshError(f"--function must be one of {FUNCTIONS}, got {spec!r}")


def run(args) -> int:
    size = _parse_size(args.size)
    view = _parse_view(args.view)
    out = _check_output(args.output, ".png", "-o")
    depth_path = _check_output(args.depth, ".npy", "--depth")
    if args.epsilon is None:
        args.epsilon = DEFAULT_EPSILON if args.function else MESH_EPSILON
    if not args.epsilon > 0:
        raise MeshError(f"--epsilon must be > 0, got {args.epsilon}")
    if args.max_steps < 1:
        raise MeshError(f"--max-steps must be >= 1, got {args.max_steps}")
    if (args.mesh is None) == (args.function is None):
        raise MeshError("give either MESH or --function, not both (and not neither)")
    extra = {}
    if args.function:
        fn = parse_function(args.function)
        name = args.function
        camera = orbit_camera(fn.bounds, view=view, fov=args.fov, size=size, up=args.up)
        with progress_bar(args.quiet) as progress:
            r = render_function(fn, camera, level=args.level, epsilon=args.epsilon,
                                max_steps=args.max_steps, progress=progress)
    else:
        mesh = read_input(args.mesh, args)
        name = Path(args.mesh).name
        F = mesh.F
        if not args.no_orient:
            from meshfix.winding.orient import orient

            o = orient(mesh.V, mesh.F)
            F = o.F
            extra["orientation"] = o.report
        camera = orbit_camera(np.stack([mesh.V.min(axis=0), mesh.V.max(axis=0)]), view=view,
                              fov=args.fov, size=size, up=args.up)
        with progress_bar(args.quiet) as progress:
            r = render_mesh(mesh.V, F, camera, highlight_fills=args.highlight_fills,
                            epsilon=args.epsilon, max_steps=args.max_steps, progress=progress)
    write_png(out, r.image)
    if depth_path is not None:
        buf = io.BytesIO()
        np.save(buf, r.depth)
        atomic_write_bytes(depth_path, buf.getvalue())
    s = r.summary()
    fills = "" if args.function else f"fills {100 * s['fill_fraction']:.1f}%, "
    line = (
        f"{name}: {size[0]}x{size[1]}, hit {100 * s['hit_fraction']:.1f}% of pixels, {fills}"
        f"steps mean {s['mean_steps']:.1f} max {s['max_steps']}, {s['seconds']:.2f} s -> {out}"
    )
    if s["max_steps_misses"]:
        line += f" ({s['max_steps_misses']} rays ran out of steps)"
    stdout.print(line, markup=False, soft_wrap=True)
    if args.stats:
        reasons = np.bincount(r.hits.reason, minlength=len(REASONS))
        s["reasons"] = {REASONS[i]: int(c) for i, c in enumerate(reasons)}
        s.update(extra)
        stdout.print(json.dumps(s, indent=2), markup=False, soft_wrap=True)
    if not args.quiet and s["hit_fraction"] == 0:
        stderr.print("meshfix: warning: no pixel hit the surface (check --view / --up)")
    return 0

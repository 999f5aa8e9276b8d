"""``meshfix render``: ray-trace the repaired surface of a mesh, or a harmonic function's level set."""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

from meshfix.cli._common import (
    add_quiet,
    add_read_options,
    check_distinct,
    check_writable,
    plural,
    progress_bar,
    read_input,
    stderr,
    stdout,
)
from meshfix.cli.commands import SUMMARY
from meshfix.defaults import (
    DEFAULT_EPSILON,
    DEFAULT_FOV,
    DEFAULT_MAX_STEPS,
    DEFAULT_VIEW,
    MESH_EPSILON,
    RENDER_MAX_BYTES,
    RENDER_STEPS_LIMIT,
)
from meshfix.errors import MeshError
from meshfix.io import atomic_write_bytes

FUNCTIONS = "polygon:FILE | sph:L,M | hsph:L,M1,M2[,W] | riemann:NAME[:N][:re|im] | points:FILE | gyroid"
RIEMANN_NAMES = "log, sqrt, root:N, pow:N, exp"
FUNCTION_HELP = (
    "render a harmonic function's level set instead of a mesh. "
    "polygon:FILE: solid angle of closed loops (an OBJ's f/l lines, or blocks of 'x y z' lines); "
    "sph:L,M: spherical harmonic r^l·Y_lm, 0 <= |M| <= L <= 16; "
    "hsph:L,M1,M2[,W]: hyperspherical harmonic of R^4 (|M1| + |M2| <= L <= 16, L - |M1| - |M2| even), "
    "sliced at w = W (default 0.3) and traced with the 4D step; "
    f"riemann:NAME[:N][:re|im]: the Riemann surface z = Re or Im g(x + iy) for NAME in {RIEMANN_NAMES} "
    "(e.g. riemann:log is the helicoid Im log, riemann:root:3:im, riemann:pow:4:re; roots have N sheets, "
    "2 <= N <= 12, powers 1 <= N <= 16); "
    "points:FILE: dipole sum of oriented points (rows x y z nx ny nz [area], or a mesh's faces); "
    "gyroid: the gyroid as a slice of a 4D harmonic function"
)
RENDER_MAX_STEPS = 2000
"""Fewer steps than the library default: a render stays fast, and the few rays that run out
(near critical points or hole rims) are counted in the summary line."""


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "render",
        help=SUMMARY["render"],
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
    p.add_argument("--function", metavar="SPEC", help=FUNCTION_HELP)
    p.add_argument("--size", default="800x600", metavar="WxH",
                   help="image size (default 800x600; at most 16384 a side, and refused up front when "
                        f"its memory estimate is over {RENDER_MAX_BYTES / 2**30:g} GiB, about 21 million pixels)")
    p.add_argument("--view", default=f"{DEFAULT_VIEW[0]:g},{DEFAULT_VIEW[1]:g}", metavar="AZ,EL",
                   help="azimuth and elevation in degrees (default %(default)s; write "
                        "negative ones as --view=-60,-30)")
    p.add_argument("--up", choices=("auto", "x", "y", "z"), default="auto",
                   help="world axis up (default auto: the file's convention, +y for glTF/GLB and OBJ, "
                        "+z for STL and 3MF; else the axis of least extent; z for --function)")
    p.add_argument("--fov", type=float, default=DEFAULT_FOV, metavar="DEG",
                   help="vertical field of view (default %(default)s); the model is framed at any fov, "
                        "so a narrow one looks from far (flat perspective), a wide one from close up")
    p.add_argument("--highlight-fills", action="store_true",
                   help="draw the fill surfaces over holes in orange")
    p.add_argument("--texture", default="none", metavar="auto|checker[:N]|IMAGE",
                   help="colour the faces through their UVs (OBJ vt, PLY texture coordinates, glTF "
                        "TEXCOORD_0): auto, each material's map_Kd image when it can be read (else shaded "
                        "as usual); checker[:N], a generated checker of N squares a side (default 8; shows the UV layout and its seams); or "
                        "an image file for every face with UVs. Fills over holes and faces without UVs "
                        "are shaded as usual. Default none")
    p.add_argument("--depth", metavar="DEPTH.npy", help="also save the (h, w) float64 depth (inf = miss)")
    p.add_argument("--stats", action="store_true",
                   help="print detailed statistics as JSON on stdout (stdout is then only the JSON; "
                        "the summary line goes to stderr)")
    p.add_argument("--level", type=float, help="level of --function (default: its own)")
    p.add_argument("--epsilon", type=float, default=None,
                   help=f"tolerance relative to the scene diagonal (default {MESH_EPSILON:g} for "
                        f"meshes, {DEFAULT_EPSILON:g} for functions)")
    p.add_argument("--max-steps", type=int, default=RENDER_MAX_STEPS, metavar="N",
                   help="Harnack steps per ray before it counts as a miss (default %(default)s; "
                        f"the library default is {DEFAULT_MAX_STEPS}; at most {RENDER_STEPS_LIMIT})")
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
    if not (math.isfinite(az) and math.isfinite(el)):
        raise MeshError(f"--view must be finite, got {text!r}")
    return az, el


def _check_output(path: str | None, suffix: str, flag: str) -> Path | None:
    if path is None:
        return None
    p = Path(path)
    if p.suffix.lower() != suffix:
        raise MeshError(f"{p}: {flag} must be a {suffix} file")
    return check_writable(p, what=f"{flag} output")


def _ints(arg: str, spec: str, form: str) -> list[int]:
    try:
        return [int(v) for v in arg.split(",")]
    except ValueError:
        raise MeshError(f"--function {form}, got {spec!r}") from None


def function_inputs(spec: str | None) -> list[str]:
    """The files that a ``--function`` spec reads (``polygon:FILE``, ``points:FILE``)."""
    if not spec:
        return []
    kind, _, arg = spec.partition(":")
    return [arg] if kind.strip().lower() in ("polygon", "points") and arg else []


def parse_riemann(spec: str, arg: str, *, level: float | None = None):
    """``riemann:NAME[:N][:re|im]`` -> :class:`meshfix.trace.RiemannGraph` (its heights follow ``level``)."""
    from meshfix.trace import riemann_surface

    tok = [t.strip().lower() for t in arg.split(":")] if arg else []
    part = tok.pop() if tok and tok[-1] in ("re", "im") else None
    form = (f"riemann needs NAME[:N][:re|im] with NAME one of {RIEMANN_NAMES} "
            "(e.g. riemann:log, riemann:root:3:im)")
    if not tok or len(tok) > 2:
        raise MeshError(f"--function {form}, got {spec!r}")
    n = None
    if len(tok) == 2:
        try:
            n = int(tok[1])
        except ValueError:
            raise MeshError(f"--function {form}, got {spec!r}") from None
    return riemann_surface(tok[0], n=n, part=part, **({} if level is None else {"level": level}))


def parse_function(spec: str, *, level: float | None = None):
    """Build a harmonic function from a ``--function`` spec (see ``FUNCTIONS``).

    ``level`` is the --level to trace; a Riemann surface is built at it (its sheets and
    its box follow the level).
    """
    from meshfix.points import read_oriented_points
    from meshfix.trace import (
        DipoleSum,
        Gyroid,
        HypersphericalHarmonic,
        SphericalHarmonic,
        polygon_solid_angle,
        read_loops,
    )

    kind, _, arg = (spec or "").partition(":")
    kind = kind.strip().lower()
    if kind == "gyroid" and not arg:
        return Gyroid()
    if kind == "sph":
        v = _ints(arg, spec, "sph needs integers L,M (e.g. sph:4,2)")
        if len(v) != 2:
            raise MeshError(f"--function sph needs integers L,M (e.g. sph:4,2), got {spec!r}")
        return SphericalHarmonic(*v)
    if kind == "hsph":
        form = "hsph needs integers L,M1,M2 and an optional slice W (e.g. hsph:4,2,0 or hsph:4,2,0,0.5)"
        parts = arg.split(",")
        if len(parts) not in (3, 4):
            raise MeshError(f"--function {form}, got {spec!r}")
        v = _ints(",".join(parts[:3]), spec, form)
        try:
            w = float(parts[3]) if len(parts) == 4 else None
        except ValueError:
            raise MeshError(f"--function {form}, got {spec!r}") from None
        return HypersphericalHarmonic(*v, w=w)
    if kind == "riemann":
        return parse_riemann(spec, arg, level=level)
    if kind == "polygon" and arg:
        return polygon_solid_angle(read_loops(arg))
    if kind == "points" and arg:
        return DipoleSum(*read_oriented_points(arg))
    raise MeshError(f"--function must be one of {FUNCTIONS}, got {spec!r}")


def _texture(args, mesh):
    """The --texture of MESH (None: shaded as usual); with auto, a note when it has UVs but no
    texture image can be read."""
    import warnings

    if args.texture == "none":
        return None
    from meshfix.attributes import AttributeWarning, read_attributes
    from meshfix.trace import mesh_texture

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AttributeWarning)  # what cannot be read is said below
        attrs = read_attributes(args.mesh, mesh)
    texture = mesh_texture(mesh.V, mesh.F, attrs, args.texture)
    if texture is None and attrs.uv is not None and not args.quiet:
        stderr.print(f"meshfix: note: {args.mesh} has UVs but no texture image that can be read (map_Kd); "
                     "shaded as usual (--texture checker shows the UVs)", markup=False, soft_wrap=True)
    return texture


def run(args) -> int:
    import numpy as np

    from meshfix.trace import auto_up, orbit_camera, render_function, render_mesh, write_png
    from meshfix.trace.harnack import REASONS
    from meshfix.trace.render_budget import check_render_budget

    size = _parse_size(args.size)
    view = _parse_view(args.view)
    if (args.mesh is None) == (args.function is None):
        raise MeshError("give either MESH or --function, not both (and not neither)")
    if args.function is not None and not args.function.strip():
        raise MeshError(f"--function is empty; give one of {FUNCTIONS}")
    # every output is checked before any work: distinct from the inputs and from each
    # other, and writable
    if args.function is not None and args.texture != "none":
        raise MeshError("--texture colours a mesh's faces; a --function has none")
    check_distinct([args.mesh, *function_inputs(args.function)], [args.output, args.depth])
    out = _check_output(args.output, ".png", "-o")
    depth_path = _check_output(args.depth, ".npy", "--depth")
    if args.epsilon is None:
        args.epsilon = DEFAULT_EPSILON if args.function else MESH_EPSILON
    if not args.epsilon > 0:
        raise MeshError(f"--epsilon must be > 0, got {args.epsilon}")
    check_render_budget(*size, args.max_steps)  # memory and steps, before any work
    extra = {}
    if args.function is not None:
        fn = parse_function(args.function, level=args.level)
        name = args.function
        up = "z" if args.up == "auto" else args.up  # functions are defined z-up
        camera = orbit_camera(fn.bounds, view=view, fov=args.fov, size=size, up=up)
        with progress_bar(args.quiet) as progress:
            r = render_function(fn, camera, level=args.level, epsilon=args.epsilon,
                                max_steps=args.max_steps, progress=progress)
    else:
        mesh = read_input(args.mesh, args)
        name = Path(args.mesh).name
        F = mesh.F
        texture = _texture(args, mesh)
        source = None
        if not args.no_orient:
            from meshfix.winding.orient import orient

            o = orient(mesh.V, mesh.F)
            F, source = o.F, o.source
            extra["orientation"] = o.report
        up = auto_up(mesh.V, args.mesh) if args.up == "auto" else args.up
        camera = orbit_camera(np.stack([mesh.V.min(axis=0), mesh.V.max(axis=0)]), view=view,
                              fov=args.fov, size=size, up=up, points=mesh.V)
        with progress_bar(args.quiet) as progress:
            r = render_mesh(mesh.V, F, camera, highlight_fills=args.highlight_fills,
                            epsilon=args.epsilon, max_steps=args.max_steps, progress=progress,
                            texture=texture, texture_source=source)
    write_png(out, r.image)
    if depth_path is not None:
        buf = io.BytesIO()
        np.save(buf, r.depth)
        atomic_write_bytes(depth_path, buf.getvalue())
    s = r.summary()
    fills = "" if args.function is not None else f"fills {100 * s['fill_fraction']:.1f}%, "
    line = (
        f"{name}: {size[0]}x{size[1]}, hit {100 * s['hit_fraction']:.1f}% of pixels, {fills}"
        f"steps mean {s['mean_steps']:.1f} max {s['max_steps']}, {s['seconds']:.2f} s -> {out}"
    )
    if s["max_steps_misses"]:
        n = s["max_steps_misses"]
        line += f" ({plural(n, 'ray')} ran out of steps)"
    # with --stats, stdout is only the JSON (a pipe into a JSON reader); the line goes to stderr
    (stderr if args.stats else stdout).print(line, markup=False, soft_wrap=True)
    if args.stats:
        reasons = np.bincount(r.hits.reason, minlength=len(REASONS))
        s["reasons"] = {REASONS[i]: int(c) for i, c in enumerate(reasons)}
        s.update(extra)
        stdout.print(json.dumps(s, indent=2), markup=False, soft_wrap=True)
    if not args.quiet and s["hit_fraction"] == 0:
        stderr.print("meshfix: warning: no pixel hit the surface (check --view / --up)")
    return 0

"""``meshfix repair IN -o OUT``: a watertight, manifold, outward mesh with a certificate."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

from meshfix.cli._common import (
    add_quiet,
    add_read_options,
    add_repair_options,
    check_distinct,
    check_writable,
    progress_bar,
    read_input,
    stderr,
    stdout,
)
from meshfix.errors import MeshError
from meshfix.io import WRITE_FORMATS, TopologyLostWarning, atomic_write_bytes, write_mesh
from meshfix.mesh import Mesh
from meshfix.pipeline import check_options, repair

EXIT_UNCERTIFIED = 3
"""Exit code when the result fails its certificate (no mesh is written)."""


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "repair",
        help="repair a mesh into a certified watertight manifold",
        description=(
            "Orient the faces, then either keep the input's own triangles where they bound "
            "the solid w > 1/2 of the generalized winding number and fill the holes on its "
            "w = 1/2 surface (--method exact), or extract the 1/2 level set on a grid "
            "(sparse, with exact crossings: --method harnack; or dense marching cubes: "
            "--method mc); --method auto is exact where that certifies, else harnack. "
            "Then certify the result: closed 2-manifold edges, no degenerate face, "
            "manifold3d status NoError, outward with positive volume, no two faces crossing. "
            "A mesh that fails a check is not written and the exit code is 3 (--report is still "
            "written and names the check); any other error is one line and exit code 1, and a "
            "command line that does not parse exits 2. Example: meshfix repair scan.stl -o "
            "fixed.ply --report report.json"
        ),
    )
    p.add_argument("input", metavar="IN", help="OBJ, OFF, PLY, STL, GLB/glTF or 3MF file")
    p.add_argument("-o", "--output", required=True, metavar="OUT",
                   help=f"repaired mesh ({', '.join('.' + f for f in WRITE_FORMATS)})")
    add_repair_options(p)
    from meshfix.extract.exact.pipeline import DEFAULT_FILL, FILLS

    p.add_argument("--fill", choices=FILLS, default=DEFAULT_FILL,
                   help="hole fills of the exact method: sheet puts them on the w = 1/2 fill surface; "
                        "fair starts from it and fairs them (Liepa 2003), tangent to the mesh around "
                        f"(default {DEFAULT_FILL})")
    p.add_argument("--report", metavar="JSON",
                   help="write the full report (certificate, timings, ...) here; it is written "
                        "also when the certificate fails, and then names the failed checks")
    add_read_options(p)
    add_quiet(p)
    p.set_defaults(run=run)


def check_output_path(out: Path, source: Path) -> None:
    """Fail before any work when OUT cannot be written."""
    fmt = out.suffix.lower().lstrip(".")
    if fmt not in WRITE_FORMATS:
        raise MeshError(f"{out}: cannot write format '.{fmt}' (writable: {', '.join(WRITE_FORMATS)})")
    check_distinct([source], [out])
    check_writable(out)


def run(args) -> int:
    src, out = Path(args.input), Path(args.output)
    check_options(resolution=args.resolution, method=args.method, target_faces=args.target_faces)
    check_output_path(out, src)
    if args.report:
        check_distinct([src], [out, args.report])
        check_writable(args.report, what="report")
    mesh = read_input(src, args)
    with progress_bar(args.quiet) as progress:
        r = repair(mesh.V, mesh.F, resolution=args.resolution, method=args.method,
                   target_faces=args.target_faces, fill=args.fill, progress=progress)
    write_error = None
    if r.certified:
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", TopologyLostWarning)
                write_mesh(out, Mesh(V=r.V, F=r.F, name=mesh.name, path=mesh.path), certified=True)
            for w in caught:
                if issubclass(w.category, TopologyLostWarning):
                    stderr.print(f"meshfix: warning: {w.message}", markup=False, soft_wrap=True)
                else:  # not ours: pass it on as it came
                    warnings.showwarning(w.message, w.category, w.filename, w.lineno)
        except MeshError as exc:  # the format cannot hold the certified mesh
            write_error = exc
    written = r.certified and write_error is None
    report = dict(r.report, source=str(src), output_path=str(out) if written else None,
                  write_error=None if write_error is None else str(write_error))
    if args.report:
        # written either way: when the certificate fails it says which check
        atomic_write_bytes(Path(args.report), (json.dumps(report, indent=2) + "\n").encode())
    if write_error is not None:
        raise write_error
    cert = r.report["certificate"]
    if not r.certified:
        stderr.print(f"meshfix: error: certificate failed: {', '.join(cert['failed'])}; "
                     f"{out} was not written", markup=False, soft_wrap=True)
        return EXIT_UNCERTIFIED
    stdout.print(summary(r.report, out), markup=False, soft_wrap=True)
    return 0


def summary(report: dict, out) -> str:
    """The one-line summary: faces, holes filled, components, time, certificate."""
    o = report["output"]
    n_in = len(report["components"])
    kept = sum(c["fate"] == "on surface" for c in report["components"])
    return (f"{out}: {o['faces']} faces{_target(o.get('decimation'))}, {o['holes_filled']} holes filled, "
            f"{n_in} input components -> {o['shells']} shells ({kept} on surface), "
            f"{report['timings']['total']:.2f} s, certificate "
            f"{'ok' if report['certificate']['ok'] else 'FAILED'} ({_how(report)})")


def _target(decimation: dict | None) -> str:
    """" (target 5000)", or why the faces stopped above the target."""
    if not decimation:
        return ""
    if decimation.get("skipped"):
        return f" (not decimated: {decimation['skipped']})"
    if decimation["reached"]:
        return f" (target {decimation['target_faces']})"
    return f" (target {decimation['target_faces']}: the fewest that certified)"


def _how(report: dict) -> str:
    """Which method made the mesh: "harnack, N=256", "exact, 98.7% of the input kept", or the fallback."""
    grid = report.get("grid")
    if grid is not None:
        how = f"{report.get('chosen', report['method'])}, N={grid['resolution']}"
    else:
        how = f"exact, {100 * report['kept']['share_of_input_area']:.1f}% of the input kept"
    fallback = report.get("fallback")
    if fallback:
        how = f"auto: {how}; exact fell back: {fallback['reason']}"
    elif report["method"] == "auto":
        how = f"auto: {how}"
    return how

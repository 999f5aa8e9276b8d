"""``meshfix repair IN -o OUT``: a watertight, manifold, outward mesh with a certificate."""

from __future__ import annotations

import json
import sys
import warnings
from pathlib import Path

from meshfix.cli._attributes import carry, read_for_repair
from meshfix.cli._common import (
    add_quiet,
    add_read_options,
    add_fill_option,
    add_repair_options,
    add_selection_options,
    add_sheet_options,
    check_distinct,
    check_writable,
    plural,
    progress_bar,
    read_input,
    selection_options,
    stderr,
    thickness_option,
    stdout,
)
from meshfix.cli.commands import SUMMARY
from meshfix.errors import MeshError
from meshfix.face_source import check_face_map_path, write_face_map
from meshfix.io import FLOAT32_FORMATS, WRITE_FORMATS, TopologyLostWarning, atomic_write_bytes, check_write_format, mesh_bytes
from meshfix.mesh import Mesh

EXIT_UNCERTIFIED = 3
"""Exit code when the result fails its certificate (no mesh is written)."""


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "repair",
        help=SUMMARY["repair"],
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
                   help=f"repaired mesh ({', '.join('.' + f for f in WRITE_FORMATS)}); '-' writes it to "
                        "stdout in --format (the summary line then goes to stderr)")
    p.add_argument("--format", choices=WRITE_FORMATS, metavar="FMT",
                   help="output format: needed with -o -; with a file it must match OUT's extension")
    add_repair_options(p)
    add_fill_option(p)
    p.add_argument("--report", metavar="JSON",
                   help="write the full report (certificate, timings, ...) here ('-': to stdout, the "
                        "summary line then goes to stderr); it is written also when the certificate "
                        "fails, and then names the failed checks")
    p.add_argument("--face-map", metavar="MAP",
                   help="also write, with the mesh, the input face of each output face: MAP.npy holds "
                        "face_source, (m,) int64, the row of IN's faces (as meshfix reads them, polygons "
                        "split into triangles) that output face i is part of, -1 for added faces (hole "
                        "fills; every face of the grid methods); MAP.npz holds it and corner_bary, "
                        "(m, 3, 3) float64, the barycentric coordinates of each output corner in its "
                        "source face's three corners (NaN rows for added faces)")
    p.add_argument("--force", action="store_true",
                   help="write the mesh even when it fails its certificate (stderr warns; the exit "
                        "code is still 3)")
    p.add_argument("--no-attributes", action="store_true",
                   help="write the geometry alone; by default UVs, normals, colours, materials and PLY "
                        "properties are carried to an .obj, .ply or .glb/.gltf output through the repair's "
                        "face map, and the report's \"attributes\" says what was kept and dropped")
    add_sheet_options(p)
    add_selection_options(p)
    add_read_options(p)
    add_quiet(p)
    p.set_defaults(run=run)


def output_format(out: str, fmt: str | None) -> str:
    """The format to write: from --format, or OUT's extension; ``-`` (stdout) needs --format."""
    if out == "-":
        if fmt is None:
            raise MeshError(f"-o - writes the mesh to stdout and needs --format ({'|'.join(WRITE_FORMATS)})")
        return fmt
    ext = Path(out).suffix.lower().lstrip(".")
    check_write_format(ext, out)
    if fmt is not None and fmt != ext:
        raise MeshError(f"{out}: --format {fmt} does not match the extension '.{ext}'")
    return ext


def check_output_path(out: Path, source: Path) -> None:
    """Fail before any work when OUT cannot be written."""
    check_write_format(out.suffix.lower().lstrip("."), out)
    check_distinct([source], [out])
    check_writable(out)


def check_open_format(fmt: str, sel) -> None:
    """Refuse a float32 format when holes may stay open: the open certificate needs each open
    hole's corners exactly as in the input, which float32 coordinates would round."""
    if sel.limits_holes and fmt in FLOAT32_FORMATS:
        raise MeshError(f"holes left open need a float64 format (.ply, .obj or .off) to keep their corners "
                        f"exactly as in the input; .{fmt} stores float32")


def run(args) -> int:
    from meshfix.pipeline import check_options, repair

    src = Path(args.input)
    sel = check_options(resolution=args.resolution, method=args.method, target_faces=args.target_faces,
                        fill=args.fill, sheets=args.sheets, thickness=thickness_option(args.thickness),
                        **selection_options(args))
    fmt = output_format(args.output, args.format)
    check_open_format(fmt, sel)
    to_stdout = args.output == "-"
    if to_stdout and args.report == "-":
        raise MeshError("-o - and --report - both want stdout; send one of them to a file")
    out = None if to_stdout else Path(args.output)
    if out is not None:
        check_output_path(out, src)
    if args.report and args.report != "-":
        check_distinct([src], [out, args.report])
        check_writable(args.report, what="report")
    if args.face_map:
        check_face_map_path(args.face_map)
        check_distinct([src], [out, None if args.report == "-" else args.report, args.face_map])
        check_writable(args.face_map, what="face map")
    mesh = read_input(src, args)
    attrs = read_for_repair(src, mesh, fmt, args, out)
    with progress_bar(args.quiet) as progress:
        r = repair(mesh, resolution=args.resolution, method=args.method,
                   target_faces=args.target_faces, fill=args.fill, sheets=args.sheets,
                   thickness=thickness_option(args.thickness), progress=progress, **selection_options(args))
    carried, attr_report = carry(mesh, attrs, r, to_stdout=to_stdout, fmt=fmt)
    shown = "stdout" if to_stdout else out
    write_error = None
    data = None
    side: dict = {}  # files written beside OUT: an OBJ's .mtl and textures
    if r.certified or (args.force and len(r.F)):
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", TopologyLostWarning)
                if carried is not None:
                    from meshfix.attributes import carried_files

                    main_path = out if out is not None else Path(f"stdout.{fmt}")
                    side = carried_files(main_path, r.V, r.F, carried, attr_report, certified=r.certified)
                    data = side.pop(main_path)
                else:
                    data = mesh_bytes(Mesh(V=r.V, F=r.F, name=mesh.name, path=mesh.path), fmt,
                                      certified=r.certified, name=shown)
            for w in caught:
                if issubclass(w.category, TopologyLostWarning):
                    stderr.print(f"meshfix: warning: {w.message}", markup=False, soft_wrap=True)
                else:  # not ours: pass it on as it came
                    warnings.showwarning(w.message, w.category, w.filename, w.lineno)
        except MeshError as exc:  # the format cannot hold the certified mesh
            write_error = exc
    if data is not None and out is not None:  # OUT was checked before the work: distinct and writable
        for path, extra in side.items():
            atomic_write_bytes(path, extra)
        atomic_write_bytes(out, data)
    if data is not None and args.face_map:  # with the mesh it describes, never without it
        write_face_map(args.face_map, r)
    written = data is not None
    report = dict(r.report, source=str(src), output_path=str(shown) if written else None,
                  write_error=None if write_error is None else str(write_error))
    if args.face_map:
        report["face_map_path"] = str(args.face_map) if written else None
    if attr_report is not None:
        report["attributes"] = dict(attr_report, written_beside=[str(p) for p in side] if written else [])
    report_text = json.dumps(report, indent=2) + "\n"
    if args.report and args.report != "-":
        # written either way: when the certificate fails it says which check
        atomic_write_bytes(Path(args.report), report_text.encode())
    if write_error is not None:
        raise write_error
    if data is not None and to_stdout:
        sys.stdout.buffer.write(data)
        sys.stdout.buffer.flush()
    if args.report == "-":
        sys.stdout.write(report_text)
        sys.stdout.flush()
    line_to = stderr if (to_stdout or args.report == "-") else stdout
    cert = r.report["certificate"]
    if len(r.F) == 0:
        stderr.print(f"meshfix: error: the input bounds no solid (w > 1/2 nowhere: an open sheet, a single "
                     f"triangle or a double-sided surface), so the repair is empty; {shown} was not written",
                     markup=False, soft_wrap=True)
        return EXIT_UNCERTIFIED
    if not r.certified:
        what = f"{shown} was written anyway (--force)" if written else f"{shown} was not written"
        stderr.print(f"meshfix: error: certificate failed: {failed_checks(cert)}; {what}",
                     markup=False, soft_wrap=True)
        return EXIT_UNCERTIFIED
    line_to.print(summary(r.report, shown), markup=False, soft_wrap=True)
    return 0


def failed_checks(cert: dict) -> str:
    """The checks a certificate did not pass, each not run one with its reason:
    ``"no_crossings (not run: 450000 faces > 150000)"``."""
    not_run = set(cert.get("not_run", ()))
    return ", ".join(f"{n} ({cert['checks'][n].get('reason', 'not run')})" if n in not_run else n
                     for n in cert["failed"])


def summary(report: dict, out) -> str:
    """The one-line summary: faces, holes filled (and left open), components (and dropped), time,
    certificate."""
    o = report["output"]
    n_in = len(report["components"])
    kept = sum(c["fate"] == "on surface" for c in report["components"])
    left = o.get("holes_left_open")
    opened = f" ({len(left)} left open: ids {', '.join(map(str, left))})" if left else ""
    dropped = len((report.get("selection") or {}).get("components_dropped", []))
    dropped = f", {dropped} dropped by --keep" if dropped else ""
    cert = report["certificate"]
    return (f"{out}: {o['faces']} faces{_target(o.get('decimation'))}, "
            f"{plural(o['holes_filled'], 'hole')} filled{opened}, {_sheets(report.get('thin_sheets'))}"
            f"{plural(n_in, 'input component')} -> {plural(o['shells'], 'shell')} ({kept} on surface{dropped}), "
            f"{report['timings']['total']:.2f} s, {'open ' if cert.get('kind') == 'open' else ''}certificate "
            f"{'ok' if cert['ok'] else 'FAILED'} ({_how(report)})")


def _sheets(note: dict | None) -> str:
    """"2 thin sheets thickened (404 faces, T = 0.0049), " when sheets were found, else nothing."""
    found = (note or {}).get("found")
    if not found or not found.get("faces"):
        return ""
    what = f"{plural(found['patches'], 'thin sheet')} {note['action'] or 'found'} ({found['faces']} faces"
    if note.get("action") == "thickened":
        what += f", T = {note['thickness']:.3g}"
    elif note.get("action") == "failed" or (note.get("action") == "dropped" and note.get("reason")):
        what += f": {note.get('reason')}"  # dropped by the user's --sheets drop has no reason to give
    return what + "), "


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
    """Which method made the mesh: "harnack, N=256", "exact, 98.7% of the input kept",
    "exact, decimated 2356 -> 500 faces", or the fallback."""
    grid = report.get("grid")
    dec = report["output"].get("decimation")
    if grid is not None:
        how = f"{report['chosen'] or report['method']}, N={grid['resolution']}"
        if dec is not None:
            how += f", decimated {dec['faces_before']} -> {dec['faces_after']} faces"
    elif dec is not None:  # the kept triangles were collapsed with the rest: say what decimation did
        how = f"exact, decimated {dec['faces_before']} -> {dec['faces_after']} faces"
    else:
        how = f"exact, {100 * report['kept']['share_of_input_area']:.1f}% of the input kept"
    fallback = report.get("fallback")
    if fallback and fallback["to"] == "local":
        regions = fallback["regions"]
        how = (f"auto: {how}; {plural(len(regions), 'region')} ({fallback['faces_replaced']} faces) resampled "
               f"on a local grid where exact did not certify: {fallback['reason']}")
    elif fallback:
        how = f"auto: {how}; exact fell back: {fallback['reason']}"
    elif report["method"] == "auto":
        how = f"auto: {how}"
    return how

"""``meshfix info MESH``: what is broken in a mesh, as a table or as JSON."""

from __future__ import annotations

import json
from pathlib import Path

from meshfix.cli._common import add_read_options, read_input, stderr, stdout
from meshfix.cli.commands import SUMMARY

# (key, label, is a defect when nonzero / false)
ROWS = (
    ("faces", "faces", False),
    ("vertices", "vertices", False),
    ("welded_vertices", "welded vertices", False),
    ("components", "components", False),
    ("boundary_edges", "boundary edges", True),
    ("boundary_loops", "boundary loops (holes)", True),
    ("nonmanifold_edges", "non-manifold edges", True),
    ("nonmanifold_vertices", "non-manifold vertices", True),
    ("contact_edges", "contact edges", False),
    ("contact_vertices", "contact vertices", False),
    ("duplicate_faces", "duplicate faces", True),
    ("degenerate_faces", "degenerate faces", True),
    ("misoriented_edges", "misoriented edges", True),
    ("watertight", "watertight", True),
    ("winding_consistent", "winding consistent", True),
    ("signed_volume", "signed volume", False),
    ("crossing_pairs", "crossing face pairs (exact)", True),
    ("crossing_faces", "faces in a crossing pair", True),
)


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "info",
        help=SUMMARY["info"],
        description=(
            "Read a mesh and count what is broken: holes, non-manifold edges and vertices, "
            "duplicate and degenerate faces, misoriented edges, self-intersections; and list what "
            "it carries besides its geometry (UVs, normals, colours, materials and textures, other "
            "PLY properties); --json gives them under \"attributes\" with --attributes."
        ),
    )
    p.add_argument("mesh", metavar="MESH", help="OBJ, OFF, PLY, STL, GLB/glTF or 3MF file")
    p.add_argument("--json", action="store_true", help="print the counts as JSON")
    p.add_argument("--holes", action="store_true",
                   help="also list each hole (boundary loop of the oriented mesh) with its id, edges, perimeter, "
                        "diameter, planarity and the area a fill would have; the ids are those of "
                        "meshfix repair --fill-holes, stable for a given file")
    p.add_argument("--attributes", action="store_true",
                   help="with --json, also give what the file carries besides its geometry (UVs, normals, "
                        "colours, materials, other PLY properties) under \"attributes\"; the table always lists "
                        "them")
    add_read_options(p)
    p.set_defaults(run=run)


def run(args) -> int:
    from rich.table import Table

    from meshfix.diagnostics import diagnose

    mesh = read_input(args.mesh, args)
    d = diagnose(mesh).to_dict()
    if args.attributes or not args.json:
        attrs = read_attributes_quietly(args.mesh, mesh)
        if not attrs.empty or attrs.dropped or args.attributes:
            d["attributes"] = attrs.summary()
    holes = None
    if args.holes:
        from meshfix.selection import list_holes

        holes = list_holes(mesh.V, mesh.F)
        d["holes"] = holes["holes"]
        d["holes_reference"] = holes["reference"]
    note = f"{mesh.polygons_triangulated} polygons were fan-triangulated"
    if args.json:
        print(json.dumps(d, indent=2, allow_nan=False))
        if mesh.polygons_triangulated:
            stderr.print(f"meshfix: note: {note}")
        return 0
    table = Table(title=Path(args.mesh).name, title_justify="left")
    table.add_column("property")
    table.add_column("value", justify="right")
    for key, label, defect in ROWS:
        value = d[key]
        bad = defect and (value is False or (type(value) is int and value > 0))
        text = "-" if value is None else f"{value:.6g}" if isinstance(value, float) else str(value)
        table.add_row(label, f"[red]{text}[/red]" if bad else text)
    lo, hi = d["bbox"]
    table.add_row("bbox min", " ".join(f"{x:.6g}" for x in lo))
    table.add_row("bbox max", " ".join(f"{x:.6g}" for x in hi))
    if mesh.polygons_triangulated:
        table.caption = note
    stdout.print(table)
    if "attributes" in d:
        stdout.print(attribute_table(d.pop("attributes")))
    if holes is not None:
        stdout.print(hole_table(holes))
    return 0


def hole_table(holes: dict) -> Table:
    """The holes of :func:`meshfix.selection.list_holes` as a table."""
    from rich.table import Table

    t = Table(title=f"{len(holes['holes'])} holes (ids for --fill-holes)", title_justify="left")
    for name in ("id", "edges", "perimeter", "diameter", "% diag", "planarity", "fill area", "% area"):
        t.add_column(name, justify="right")
    for h in holes["holes"]:
        t.add_row(str(h["id"]), str(h["edges"]), f"{h['perimeter']:.4g}", f"{h['diameter']:.4g}",
                  f"{h['diameter_percent']:.3g}", f"{h['planarity']:.3g}", f"{h['fill_area']:.4g}",
                  f"{h['fill_area_percent']:.3g}")
    return t


def read_attributes_quietly(path, mesh):
    """The attributes of ``path``; what had to be dropped is said on stderr, one line each."""
    import warnings

    from meshfix.attributes import AttributeWarning, read_attributes

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", AttributeWarning)
        attrs = read_attributes(path, mesh)
    for w in caught:
        if issubclass(w.category, AttributeWarning):
            stderr.print(f"meshfix: warning: {w.message}", markup=False, soft_wrap=True)
        else:  # not ours: pass it on as it came
            warnings.showwarning(w.message, w.category, w.filename, w.lineno)
    return attrs


ATTRIBUTE_LABELS = (("uv", "texture coordinates"), ("normal", "normals"), ("color", "colours"))


def attribute_table(summary: dict) -> Table:
    """What :meth:`meshfix.attributes.Attributes.summary` lists, as a table."""
    from rich.table import Table

    t = Table(title="attributes (per corner)", title_justify="left")
    t.add_column("attribute")
    t.add_column("value")
    for key, label in ATTRIBUTE_LABELS:
        if key in summary:
            s = summary[key]
            t.add_row(label, f"{s['faces']} faces, {s['distinct']} distinct values")
    for mat in summary.get("materials", []):
        textures = ", ".join(f"{slot} {Path(str(path)).name}" for slot, path in mat["textures"].items())
        t.add_row(f"material {mat['name']}", f"{mat['faces']} faces" + (f"; {textures}" if textures else ""))
    if summary.get("faces_without_material"):
        t.add_row("faces without material", str(summary["faces_without_material"]))
    for key, label in (("corner_properties", "vertex properties"), ("face_properties", "face properties")):
        if summary.get(key):
            t.add_row(label, ", ".join(summary[key]))
    for d in summary["dropped"]:
        t.add_row(f"[red]dropped {d['attribute']}[/red]", d["reason"])
    return t

"""``meshfix winding MESH --points Q -o W.npy``: generalized winding numbers at query points."""

from __future__ import annotations

import argparse
import io
from pathlib import Path

from meshfix.cli._common import add_read_options, check_distinct, check_writable, read_input, stdout
from meshfix.cli.commands import SUMMARY
from meshfix.errors import MeshError
from meshfix.io import atomic_write_bytes
from meshfix.points import read_points
from meshfix.defaults import WINDING_METHODS as METHODS


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "winding",
        help=SUMMARY["winding"],
        description=(
            "Evaluate the generalized winding number w of MESH (Jacobson et al. 2013) at the "
            "points of Q (one x y z per row) and save w as a (k,) float64 .npy file. w is about "
            "1 inside a closed outward-oriented mesh and 0 outside, and degrades gracefully "
            "for meshes with holes."
        ),
    )
    p.add_argument("mesh", metavar="MESH", help="OBJ, OFF, PLY, STL, GLB/glTF or 3MF file")
    p.add_argument(
        "--points", required=True, metavar="Q", help="query points: .npy (k, 3), or .csv / .txt"
    )
    p.add_argument("-o", "--output", required=True, metavar="W.npy", help="output .npy file")
    p.add_argument(
        "--accuracy",
        choices=METHODS,
        default="fast",
        help="fast: libigl fast winding number (Barill et al. 2018); exact: direct sum (default fast)",
    )
    # the old name, which read like `repair --method`: still accepted, not advertised
    p.add_argument("--method", dest="accuracy", choices=METHODS, help=argparse.SUPPRESS)
    add_read_options(p)
    p.set_defaults(run=run)


def run(args) -> int:
    import numpy as np

    from meshfix.winding import winding_number

    out = Path(args.output)
    if out.suffix.lower() != ".npy":
        raise MeshError(f"{out}: the output must be a .npy file")
    check_distinct([args.mesh, args.points], [out])
    check_writable(out)
    mesh = read_input(args.mesh, args)
    Q = read_points(args.points)
    W = winding_number(mesh.V, mesh.F, Q, method=args.accuracy)
    buf = io.BytesIO()
    np.save(buf, W, allow_pickle=False)
    atomic_write_bytes(out, buf.getvalue())
    stdout.print(
        f"{out}: {len(W)} winding numbers ({args.accuracy}), range [{W.min():.4g}, {W.max():.4g}], "
        f"{int((W > 0.5).sum())} inside (w > 1/2)",
        soft_wrap=True,
    )
    return 0

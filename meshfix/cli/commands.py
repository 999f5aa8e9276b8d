"""The subcommands of the command line, with their one-line summaries, in a module that imports nothing.

``meshfix --help`` lists the subcommands from here without importing their modules (which bring numpy
and the mesh reader with them); ``meshfix COMMAND --help`` imports that one module.
"""

from __future__ import annotations

SUBCOMMANDS = (
    ("info", "meshfix.cli.info"),
    ("winding", "meshfix.cli.winding"),
    ("render", "meshfix.cli.render"),
    ("repair", "meshfix.cli.repair"),
    ("compare", "meshfix.cli.compare"),
    ("batch", "meshfix.cli.batch"),
    ("warmup", "meshfix.cli.warmup"),
)
"""(name, module): each module defines add_parser(subparsers) that sets a `run` default."""

SUMMARY = {
    "info": "count the defects of a mesh",
    "winding": "winding numbers of a mesh at query points",
    "render": "ray-trace the repaired surface (faces + hole fills) to a PNG",
    "repair": "repair a mesh into a certified watertight manifold",
    "compare": "compare the exact method, the sparse extraction and dense marching cubes",
    "batch": "repair many files, on a local process pool or a Dask cluster",
    "warmup": "compile the numba kernels ahead of time (first run after install)",
}
"""Each subcommand's line in ``meshfix --help``."""

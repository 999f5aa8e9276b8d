"""Defaults and choices of the public options, in a module that imports nothing.

The library modules that use these names import them from here (and keep
them under their old names), so the command line can build its parser and
print ``--help`` without loading numba, scipy or libigl.
"""

from __future__ import annotations

# --- repair (meshfix.pipeline) ----------------------------------------------

METHODS = ("auto", "exact", "harnack", "mc")
"""``auto``: exact where it certifies, else harnack; ``exact``: the input's own triangles plus
hole fills (DESIGN.md §7); ``harnack``: sparse certified grid extraction; ``mc``: dense marching cubes."""

DEFAULT_METHOD = "auto"
DEFAULT_RESOLUTION = 256

MAX_RESOLUTION = 8192
"""The largest accepted resolution: the cell count per axis must stay far below 2**21 for the
int64 corner numbering, and no real input needs more (the sparse budget usually binds first)."""

FILLS = ("sheet", "fair")
"""Hole fills of the exact method: on the w = 1/2 sheet, or faired from it (Liepa 2003)."""

DEFAULT_FILL = "fair"
"""The default fill, chosen from benchmarks/results/bench_exact.md: Chamfer to the clean mesh against
pymeshfix's, fair / sheet, was 0.89 / 1.37 on plane_holes, 1.08 / 1.02 on the bunny, 0.26 / 1.03 on spot
with 4 holes and 0.16 / 1.9 on a generated holey sphere; cube_no_bottom (a planar hole, left flat by
both) is exact either way."""

# --- winding numbers (meshfix.winding.gwn) -----------------------------------

WINDING_METHODS = ("fast", "exact")
"""``fast``: libigl's fast winding number (Barill et al. 2018); ``exact``: the direct sum."""

# --- tracing and rendering (meshfix.trace) -----------------------------------

RENDER_MAX_BYTES = 8 * 2**30
"""A render whose estimate exceeds this is refused (the same budget as the sparse extraction)."""
RENDER_STEPS_LIMIT = 100_000
"""The most Harnack steps a ray may be given (5x the library default): a ray that never converges
costs this many, and at about two million steps a second a million such rays take a day."""

DEFAULT_FOV = 35.0
"""Vertical field of view in degrees."""
DEFAULT_VIEW = (30.0, 20.0)
"""Azimuth and elevation in degrees."""

DEFAULT_EPSILON = 1e-6
"""Harnack termination tolerance, relative to the scene's bounding-box diagonal."""
DEFAULT_MAX_STEPS = 20000
"""Iterations per ray before it is reported as a miss (``REASON_MAX_STEPS``).

Rays that pass close to a critical point (where nodal surfaces of a spherical harmonic
cross, |∇f| → 0) or graze a fill converge slowly; with 2000 steps 3.6% of the rays of the
benchmark's l=3 spherical harmonic ran out, with 20000 0.23% (benchmarks/bench_trace.py)."""

MESH_EPSILON = 1e-5
"""Default tolerance of trace_mesh, relative to the mesh's diagonal. Face hits are exact
(float64 on the triangle); only fill hits stop within it, and 1e-5 of the diagonal is two
orders below the marching-cubes baseline's error, at 12% less time than 1e-6 on the bunny."""

# --- thin sheets (meshfix.extract.thicken, DESIGN.md §5b) ----------------------

SHEETS = ("thicken", "drop")
"""What becomes of a thin sheet (an open or double-sided surface with w < 1/2 on both sides):
``thicken`` makes it a closed shell of thickness ``--thickness`` unioned with the solid;
``drop`` leaves it out (w = 1/2 does not see it), as before sheets were detected."""

DEFAULT_SHEETS = "thicken"

DEFAULT_THICKNESS = "0.2%"
"""The shell's thickness: 0.2% of the bounding-box diagonal (a 1 m model gets a 2 mm wing)."""

"""Ray tracing level sets of harmonic functions (Harnack tracing) and of broken meshes' winding numbers.

Gillespie, Yang, Botsch, Crane, "Ray Tracing Harmonic Functions", SIGGRAPH 2024.
"""

from meshfix.trace.baselines import brute_force_mesh, brute_force_trace, ray_march, sphere_trace
from meshfix.trace.camera import Camera, auto_up, orbit_camera
from meshfix.trace.functions import (
    DipoleSum,
    FillSolidAngle,
    Gyroid,
    SphericalHarmonic,
    polygon_solid_angle,
    read_loops,
)
from meshfix.trace.harnack import (
    KIND_FACE,
    KIND_FILL,
    KIND_LEVEL,
    KIND_MISS,
    REASON_BOUNDARY,
    REASON_CULLED,
    REASON_FACE,
    REASON_LEVEL,
    REASON_MAX_STEPS,
    REASON_TMAX,
    REASONS,
    HarmonicFunction,
    HarnackTracer,
    Hits,
    harnack_step,
    harnack_trace,
)
from meshfix.trace.hyperspherical import HypersphericalHarmonic
from meshfix.trace.mesh_trace import MeshTracer, trace_mesh
from meshfix.trace.rendering import Rendering, render, render_function, render_mesh, shade, write_png
from meshfix.trace.riemann import RiemannGraph, riemann_surface
from meshfix.trace.texture import Texture, checker_image, mesh_texture

__all__ = [
    "KIND_FACE",
    "KIND_FILL",
    "KIND_LEVEL",
    "KIND_MISS",
    "REASONS",
    "REASON_BOUNDARY",
    "REASON_CULLED",
    "REASON_FACE",
    "REASON_LEVEL",
    "REASON_MAX_STEPS",
    "REASON_TMAX",
    "Camera",
    "DipoleSum",
    "FillSolidAngle",
    "Gyroid",
    "HarmonicFunction",
    "HarnackTracer",
    "Hits",
    "HypersphericalHarmonic",
    "MeshTracer",
    "Rendering",
    "RiemannGraph",
    "SphericalHarmonic",
    "brute_force_mesh",
    "brute_force_trace",
    "harnack_step",
    "harnack_trace",
    "orbit_camera",
    "auto_up",
    "polygon_solid_angle",
    "ray_march",
    "read_loops",
    "render",
    "render_function",
    "render_mesh",
    "Texture",
    "checker_image",
    "mesh_texture",
    "riemann_surface",
    "shade",
    "sphere_trace",
    "trace_mesh",
    "write_png",
]

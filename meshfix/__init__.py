"""meshfix: repair broken triangle meshes with generalized winding numbers and Harnack tracing.

Public names are imported lazily so that ``import meshfix`` stays light and
heavy back ends (Embree, numba kernels) load only when used.

numba's parallel kernels run on a fork-safe threading layer (TBB where it is installed, else
numba's workqueue), unless ``NUMBA_THREADING_LAYER`` says otherwise: the exact method runs native
calls in forked children that Ctrl-C can end (:func:`meshfix.extract.exact.budget.run_native`), and
GNU OpenMP, numba's default on Linux, aborts a forked child that launches a parallel kernel.
"""

from __future__ import annotations

import importlib
import os

os.environ.setdefault("NUMBA_THREADING_LAYER", "forksafe")  # read by numba when it is first imported

# public name -> module that defines it
_EXPORTS = {
    "MeshError": "meshfix.errors",
    "MeshfixWarning": "meshfix.errors",
    "UncertifiedWarning": "meshfix.errors",
    "Mesh": "meshfix.mesh",
    "read_mesh": "meshfix.io",
    "write_mesh": "meshfix.io",
    "Attributes": "meshfix.attributes",
    "read_attributes": "meshfix.attributes",
    "transfer_attributes": "meshfix.attributes",
    "write_attributed": "meshfix.attributes",
    "read_points": "meshfix.points",
    "diagnose": "meshfix.diagnostics",
    "Diagnostics": "meshfix.diagnostics",
    "winding_number": "meshfix.winding",
    "singular_edges": "meshfix.winding",
    "fill_solid_angle": "meshfix.winding",
    "fill_solid_angle_gradient": "meshfix.winding",
    "orient": "meshfix.winding.orient",
    "Hits": "meshfix.trace",
    "HarnackTracer": "meshfix.trace",
    "harnack_trace": "meshfix.trace",
    "trace_mesh": "meshfix.trace",
    "render": "meshfix.trace",
    "repair": "meshfix.pipeline",
    "Repair": "meshfix.result",
    "run_batch": "meshfix.batch",
    "BatchResult": "meshfix.batch",
    "warmup": "meshfix.kernels",
}

__all__ = ["__version__", *_EXPORTS]


def __getattr__(name: str):
    if name == "__version__":  # from the installed metadata, read when asked (importlib.metadata costs
        # 20-40 ms to import, on every run otherwise)
        from importlib.metadata import PackageNotFoundError, version

        try:
            value = version("meshfix")
        except PackageNotFoundError:  # pragma: no cover - running from a source tree
            value = "0+unknown"
        globals()["__version__"] = value
        return value
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'meshfix' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)


def __dir__():
    return sorted(__all__)

"""What a repair returns: the mesh, and one report schema shared by every method.

Every method's report has every key of :data:`REPORT_KEYS`; a part that does not apply to the
method that ran is ``None`` (``grid`` for the exact method, ``kept`` and ``added`` for the grid
methods, ``chosen`` and ``fallback`` outside ``auto``, ``selection`` without the options of issue 22),
never a missing key.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

REPORT_KEYS = ("method", "chosen", "fallback", "input", "orientation", "grid", "extraction",
               "cleanup", "second_pass", "kept", "added", "output", "components", "selection", "thin_sheets",
               "certificate", "timings")
"""The keys of every repair report, in this order."""

OUTPUT_KEYS = ("faces", "vertices", "shells", "holes_filled", "decimation", "kept_faces", "fill_faces",
               "face_source")
"""The keys of every report's ``output``."""


@dataclass(frozen=True)
class Repair:
    """A repaired mesh and the record of how it was made.

    Attributes
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
        Closed, oriented outward.
    report : dict
        JSON-serializable, with every key of :data:`REPORT_KEYS` (:func:`make_report`).
    face_source : (m,) int64
        For each output face, the row of the input F (the F that :func:`meshfix.repair` received;
        for a file, that of :func:`meshfix.io.read_mesh`) that it is part of, or -1 for an added
        face (a hole fill; every face of the grid methods, which carry no attribute).
    corner_bary : (m, 3, 3) float64
        Row ``[i, j]``: the barycentric coordinates of output corner ``j`` with respect to the three
        corners of ``F_in[face_source[i]]``, in their F order; exactly 0/1 where the corner is one of
        them, NaN rows for added faces (:mod:`meshfix.face_source`).
        ``report["output"]["face_source"]`` says how many faces trace to the input.
    """

    V: np.ndarray
    F: np.ndarray
    report: dict
    face_source: np.ndarray | None = field(default=None, repr=False)
    corner_bary: np.ndarray | None = field(default=None, repr=False)

    @property
    def certified(self) -> bool:
        """True when every check of the certificate ran and passed."""
        return bool(self.report["certificate"]["ok"])

    def __iter__(self):
        """``V, F = repair(...)``: the repaired arrays, as trimesh and libigl pass meshes."""
        return iter((self.V, self.F))

    def to_trimesh(self):
        """The repaired mesh as a ``trimesh.Trimesh`` (``process=False``: vertices and faces
        as they are, in order); the report goes into its ``metadata["meshfix"]``."""
        import trimesh

        return trimesh.Trimesh(vertices=self.V, faces=self.F, process=False,
                               metadata={"meshfix": self.report})


def make_report(**parts) -> dict:
    """A report with every key of :data:`REPORT_KEYS`, ``None`` where ``parts`` has none.

    ``parts["output"]`` likewise gets every key of :data:`OUTPUT_KEYS`.

    Example
    -------
    >>> r = make_report(method="mc")
    >>> r["kept"] is None and list(r) == list(REPORT_KEYS)
    True
    """
    unknown = set(parts) - set(REPORT_KEYS)
    if unknown:
        raise KeyError(f"not report keys: {sorted(unknown)}")
    report = {k: parts.get(k) for k in REPORT_KEYS}
    if report["output"] is not None:
        report["output"] = {k: report["output"].get(k) for k in OUTPUT_KEYS} | report["output"]
    return report


def fate_records(faces, on_surface, inside) -> list[dict]:
    """One record per input component: its faces, the shares of it on the output surface and
    inside the output solid, and its fate ("on surface", "inside union", "partly inside union"
    or "lost"), by majority.

    Parameters
    ----------
    faces : (c,) int
    on_surface, inside : (c,) float
        Shares in [0, 1].

    Returns
    -------
    list of dict
        ``component``, ``faces``, ``on_surface``, ``inside``, ``fate``.
    """
    out = []
    for c, (n, on, ins) in enumerate(zip(faces, on_surface, inside)):
        if on >= 0.5:
            fate = "on surface"
        elif on + ins >= 0.5:
            fate = "inside union" if ins > on else "partly inside union"
        else:
            fate = "lost"
        out.append({"component": c, "faces": int(n), "on_surface": round(float(on), 3),
                    "inside": round(float(ins), 3), "fate": fate})
    return out

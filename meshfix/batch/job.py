"""The bottom of meshfix.batch: a job's types, its limits' defaults, and the default worker.

:func:`repair_file` is what a child runs for one file; the runners that start children
(:mod:`meshfix.batch.jobs` for fresh ones, :mod:`meshfix.batch.warm` for warm ones) import from
here, never from each other's internals.
"""

from __future__ import annotations

import signal
import time
import warnings
from dataclasses import asdict, dataclass
from datetime import datetime, timezone

from meshfix.batch.memory import out_of_memory
from meshfix.errors import MeshError
from meshfix.io import DEFAULT_MAX_FACES

DEFAULT_TIMEOUT = 600.0
"""Seconds one file may take, from start of read to end of write."""

DEFAULT_MAX_MEMORY = 4 * 2**30
"""Address-space limit of one child in bytes (``RLIMIT_AS``): 4 GiB."""

STARTUP_TIMEOUT = 600.0
"""Seconds a warm child may take to start (interpreter, imports, loading or, on a first run,
compiling the numba kernels) before it is killed and its file fails with a ``timeout``. The
start-up is not counted against the per-file timeout, which covers one file's repair only."""

ISOLATION_MODES = ("warm", "fresh")
"""How batch files are isolated: ``warm`` children run one file after another and are replaced
after any crash, timeout or memory failure (no per-file start-up cost); ``fresh`` gives every
file a new process (the strictest isolation, at 1-2 s of start-up per file, not counted in its time)."""

POLL_SECONDS = 0.1
"""How often a waiting parent checks for cancellation."""

STDERR_TAIL = 2000
"""Characters of a subprocess child's stderr kept to explain a crash."""

EXIT_ORPHANED = 75
"""Exit code of a child whose batch process has gone."""


@dataclass(frozen=True)
class Settings:
    """Everything that changes an output file; its hash decides what ``--resume`` may skip.

    Attributes
    ----------
    resolution, method, target_faces, fill : passed to :func:`meshfix.pipeline.repair`.
    max_faces : int or None
        Inputs with more triangles are refused (``meshfix.io.read_mesh``).
    weld : bool
        Weld bit-identical vertices on reading.
    format : str
        Output format and extension.
    force : bool
        Write outputs that fail their certificate (otherwise such a file fails as ``certificate``).
    selection : tuple of (str, object) or None
        The selective-repair keywords of :func:`meshfix.pipeline.repair` (issue 22), when any is set;
        left out of :meth:`as_dict` when None, so that earlier reports' settings hashes still match.
    attributes : bool
        Carry the input's UVs, normals, colours, materials and PLY properties to an OBJ, PLY or
        GLB/glTF output through the repair's face map (:func:`meshfix.attributes.carry_attributes`).
    sheets : tuple of (str, object) or None
        ``sheets`` and ``thickness`` of :func:`meshfix.pipeline.repair` (issue 20) where they are not
        the defaults; left out of :meth:`as_dict` when None, like ``selection``.
    """

    resolution: int = 256
    method: str = "auto"  # meshfix.pipeline.DEFAULT_METHOD
    target_faces: int | None = None
    fill: str | None = None  # the exact method's default
    max_faces: int | None = DEFAULT_MAX_FACES
    weld: bool = True
    format: str = "ply"
    force: bool = False
    selection: tuple | None = None
    attributes: bool = True
    sheets: tuple | None = None

    def as_dict(self) -> dict:
        from meshfix import __version__

        d = asdict(self)
        if d["selection"] is None:
            del d["selection"]
        else:
            d["selection"] = dict(self.selection)
        if d["sheets"] is None:
            del d["sheets"]
        else:
            d["sheets"] = dict(self.sheets)
        return {**d, "meshfix": __version__}


@dataclass(frozen=True)
class Limits:
    """What one child may use: wall time in seconds and address space in bytes (None: no limit)."""

    timeout: float | None = DEFAULT_TIMEOUT
    max_memory: int | None = DEFAULT_MAX_MEMORY


@dataclass(frozen=True)
class Job:
    """One input file and where its repaired mesh goes (both absolute paths)."""

    index: int
    input: str
    output: str
    input_sha256: str
    input_bytes: int
    settings_sha256: str


class JobError(Exception):
    """A failure inside a job, with the stage it happened in (``input``, ``repair``, ``write``)."""

    def __init__(self, kind: str, message: str):
        super().__init__(message)
        self.kind = kind


def repair_file(job: Job, settings: Settings) -> dict:
    """Read, repair and atomically write one file; the default job worker.

    Returns
    -------
    dict
        Record fields: face and vertex counts in and out, ``certified``, ``write_warnings``
        (an STL write of coincident vertices, :class:`meshfix.io.TopologyLostWarning`),
        ``certificate``, ``repair`` (the rest of the repair report),
        ``timings`` (read, repair, write and the repair's own stages, seconds) and, when the input
        and output formats hold attributes and ``settings.attributes`` is set, ``attributes``: what
        was carried, faces kept bit for bit and interpolated, fill faces with and without UVs, and
        what was dropped and why (as in the report of ``meshfix repair``), with ``written_beside``,
        the files written beside the output (an OBJ's ``.mtl`` and textures).

    Raises
    ------
    JobError
        When the input cannot be read, the repair fails or the output cannot be written.
    """
    from meshfix.io import TopologyLostWarning, read_mesh, write_mesh

    t0 = time.perf_counter()
    try:
        mesh = read_mesh(job.input, weld=settings.weld, max_faces=settings.max_faces)
    except MeshError as exc:
        raise JobError("input", str(exc)) from None
    attrs = _read_attributes(job, mesh, settings)
    t1 = time.perf_counter()
    try:
        from meshfix.pipeline import repair

        r = repair(
            mesh.V,
            mesh.F,
            resolution=settings.resolution,
            method=settings.method,
            target_faces=settings.target_faces,
            fill=settings.fill,
            **dict(settings.selection or ()),
            **dict(settings.sheets or ()),
        )
    except MemoryError:
        raise
    except Exception as exc:  # any repair failure is this file's failure, not the batch's
        if out_of_memory(exc):  # e.g. a library that could not be loaded under the limit
            raise MemoryError(f"{type(exc).__name__}: {exc}") from None
        raise JobError("repair", f"{type(exc).__name__}: {exc}") from None
    t2 = time.perf_counter()
    if len(r.F) == 0:
        failed = ", ".join(r.report.get("certificate", {}).get("failed", [])) or "none"
        raise JobError("repair", f"the input bounds no solid: the repair is empty (failed checks: {failed})")
    if not r.certified and not settings.force:  # as meshfix.write_mesh and `meshfix repair` do
        failed = ", ".join(r.report["certificate"]["failed"])
        raise JobError("certificate", f"certificate failed: {failed}; not written (--force writes it)")
    carried, attr_report = (None, None) if attrs is None else _carry(mesh, attrs, r)
    side: list = []  # files written beside the output: an OBJ's .mtl and textures
    try:
        with warnings.catch_warnings(record=True) as caught:  # kept in the record, not printed
            warnings.simplefilter("always", TopologyLostWarning)
            if attr_report is None:
                write_mesh(job.output, (r.V, r.F), certified=r.certified)
            else:
                side = _write_attributed(job, attrs, r, carried, attr_report)
    except (MeshError, OSError) as exc:
        raise JobError("write", f"{type(exc).__name__}: {exc}") from None
    t3 = time.perf_counter()
    report = dict(r.report)
    return {
        "input_faces": len(mesh.F),
        "input_vertices": len(mesh.V),
        "welded_vertices": mesh.welded_vertices,
        "output_faces": len(r.F),
        "output_vertices": len(r.V),
        "certified": bool(r.certified),
        "write_warnings": [str(w.message) for w in caught if issubclass(w.category, TopologyLostWarning)],
        "certificate": report.pop("certificate", None),
        "timings": {
            "read": t1 - t0,
            "repair": t2 - t1,
            "write": t3 - t2,
            "repair_stages": report.pop("timings", None),
        },
        "repair": report,
        **({} if attr_report is None else {"attributes": dict(attr_report, written_beside=side)}),
        **({} if settings.selection is None else {
            "holes_left_open": r.report["output"].get("holes_left_open", []),
            "components_dropped": len((r.report.get("selection") or {}).get("components_dropped", []))}),
    }


def _read_attributes(job: Job, mesh, settings: Settings):
    """The input's attributes when the output format holds them, else None; what cannot be read is
    in their ``dropped`` (the warnings are not printed: the record says it)."""
    from pathlib import Path

    from meshfix.attributes import ATTRIBUTE_FORMATS, AttributeWarning, read_attributes

    if not settings.attributes or settings.format not in ATTRIBUTE_FORMATS:
        return None
    if Path(job.input).suffix.lower().lstrip(".") not in ATTRIBUTE_FORMATS:
        return None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AttributeWarning)
        return read_attributes(job.input, mesh)


def _carry(mesh, attrs, r):
    """(the output's attributes or None, the record's ``attributes`` part or None)."""
    from meshfix.attributes import carry_attributes

    if attrs.empty and not attrs.dropped:
        return None, None
    carried, report = carry_attributes(mesh, attrs, r)
    return (None if carried.empty else carried), report


def _write_attributed(job: Job, attrs, r, carried, report: dict) -> list[str]:
    """Write the output with its attributes, each file atomically, the mesh's own file last; the
    paths written beside it."""
    from pathlib import Path

    from meshfix.attributes import carried_files
    from meshfix.io import atomic_write_bytes

    out = Path(job.output)
    files = carried_files(out, r.V, r.F, carried, report, certified=r.certified,
                          protect=[job.input, *attrs.files])
    for path, data in files.items():
        atomic_write_bytes(path, data)
    return [str(p) for p in files if Path(p) != out]


def failed_record(job: Job, kind: str, error: str) -> dict:
    """The record of a job that ended before its child could report."""
    return {
        "input": job.input,
        "output": None,
        "status": "failed",
        "error": error,
        "error_kind": kind,
        "input_sha256": job.input_sha256,
        "input_bytes": job.input_bytes,
        "settings_sha256": job.settings_sha256,
        "timings": {},
        "finished_at": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }


def timed_out(limits: Limits) -> dict:
    """The record fields of a child killed at the timeout (built before the wait, so also for
    ``limits.timeout`` None, where no timeout can fire)."""
    after = "no limit" if limits.timeout is None else f"{limits.timeout:g} s"
    return {
        "status": "failed",
        "error_kind": "timeout",
        "error": f"timed out after {after} (see --timeout)",
    }


def died(exitcode: int | None, limits: Limits) -> dict:
    """The record fields of a child that crashed or exited before it reported."""
    if exitcode is not None and exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = f"signal {-exitcode}"
        how = f"crashed ({name})"
    else:
        how = f"exited with code {exitcode} before reporting"
    hint = ""
    if limits.max_memory is not None:
        # Native code that cannot allocate often aborts instead of raising MemoryError.
        hint = f"; memory limit {limits.max_memory / 2**30:.3g} GiB"
    return {"status": "failed", "error_kind": "crash", "error": f"worker process {how}{hint}"}

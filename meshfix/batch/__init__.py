"""Repair many files: a local process pool by default, or an existing Dask cluster.

:func:`run_batch` expands the inputs, gives each a safe output name under
OUTDIR, skips what an earlier run finished (``resume=True``), runs every other
file in a child process of its own (see :mod:`meshfix.batch.jobs`) and appends
one JSON line per file to the report as soon as that file ends. The report
keeps one line per input, its latest outcome (see :mod:`meshfix.batch.state`).
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from meshfix.batch.inputs import expand_inputs, output_names, resolve_output
from meshfix.batch.jobs import (
    DEFAULT_MAX_MEMORY,
    DEFAULT_TIMEOUT,
    ISOLATION_MODES,
    Job,
    Limits,
    Settings,
    remove_temp_files,
    run_isolated,
)
from meshfix.batch.state import (
    REPORT_NAME,
    ReportWriter,
    compact_report,
    file_sha256,
    finished_records,
    latest_records,
    settings_sha256,
)
from meshfix.errors import MeshError, OptionError
from meshfix.io import DEFAULT_MAX_FACES, WRITE_FORMATS

__all__ = [
    "DEFAULT_MAX_MEMORY",
    "DEFAULT_TIMEOUT",
    "ISOLATION_MODES",
    "REPORT_NAME",
    "BatchResult",
    "Job",
    "Limits",
    "Settings",
    "run_batch",
    "run_isolated",
]

CHECK_MEMORY_BELOW = 2 * 2**30
"""A ``max_memory`` under this many bytes is checked before any file runs on the local pool: one
child is started without a limit to measure what it needs (about a second), and a limit below
that is refused with one error line. (Every child also checks for itself; see
``meshfix.batch.memory.limit_memory``.)"""

LOCK_NAME = ".meshfix-batch.lock"
"""Lock file in OUTDIR: one batch at a time may write there."""


@dataclass(frozen=True)
class BatchResult:
    """What a batch did.

    Attributes
    ----------
    records : tuple of dict
        One record per input, in input order. Files that ran have the record
        written to the report; a file skipped by ``resume`` has a record with
        status ``"skipped"`` that carries its earlier results (the report keeps
        the earlier line).
    outdir : Path
    report : Path
        The JSON-lines report.
    elapsed : float
        Wall time of the batch in seconds.
    """

    records: tuple
    outdir: Path
    report: Path
    elapsed: float

    @classmethod
    def from_report(cls, report) -> BatchResult:
        """The latest record of every input in a report, e.g. one written by an earlier run.

        ``outdir`` is the report's folder and ``elapsed`` the sum of the
        records' total times.
        """
        p = Path(report)
        records = tuple(latest_records(p).values())
        elapsed = sum(float((r.get("timings") or {}).get("total") or 0.0) for r in records)
        return cls(records=records, outdir=p.parent, report=p, elapsed=elapsed)

    def count(self, status: str) -> int:
        """How many records have this status (``"ok"``, ``"failed"`` or ``"skipped"``)."""
        return sum(r["status"] == status for r in self.records)

    @property
    def ok(self) -> int:
        return self.count("ok")

    @property
    def failed(self) -> int:
        return self.count("failed")

    @property
    def skipped(self) -> int:
        return self.count("skipped")

    @property
    def failures(self) -> list[dict]:
        return [r for r in self.records if r["status"] == "failed"]

    def totals(self) -> dict:
        """Sums over finished files: faces in and out, certified outputs, seconds spent per file."""
        done = [r for r in self.records if r["status"] in ("ok", "skipped")]
        ran = [r for r in self.records if r["status"] in ("ok", "failed")]
        return {
            "files": len(self.records),
            "ok": self.ok,
            "failed": self.failed,
            "skipped": self.skipped,
            "certified": sum(bool(r.get("certified")) for r in done),
            "input_faces": sum(int(r.get("input_faces") or 0) for r in done),
            "output_faces": sum(int(r.get("output_faces") or 0) for r in done),
            "file_seconds": sum(float((r.get("timings") or {}).get("total") or 0.0) for r in ran),
            "elapsed": self.elapsed,
            # workers whose start-up compiled numba kernels (a first run after install), and how long
            # their start-ups took; neither is counted in any file's time or timeout
            "workers_compiled": sum(bool(r.get("kernels_compiled")) for r in ran),
            # files whose attributes were carried to their output, and files that lost some
            "attributes_carried": sum(bool((r.get("attributes") or {}).get("carried")) for r in done),
            "attributes_dropped": sum(bool((r.get("attributes") or {}).get("dropped")) for r in done),
            "compile_seconds": sum(float((r.get("timings") or {}).get("child_start") or 0.0)
                                   for r in ran if r.get("kernels_compiled")),
        }


def run_batch(
    inputs: Sequence,
    outdir,
    *,
    jobs: int = 1,
    resume: bool = False,
    format: str = "ply",
    report=None,
    scheduler: str | None = None,
    timeout: float | None = DEFAULT_TIMEOUT,
    max_memory: int | None = DEFAULT_MAX_MEMORY,
    resolution: int = 256,
    method: str = "auto",  # meshfix.pipeline.DEFAULT_METHOD, not imported: batch stays light
    target_faces: int | None = None,
    fill: str | None = None,
    max_faces: int | None = DEFAULT_MAX_FACES,
    weld: bool = True,
    isolation: str = "warm",
    force: bool = False,
    attributes: bool = True,
    progress: Callable[[str, float, float], None] | None = None,
    _worker=None,
    **selection,
) -> BatchResult:
    """Repair every input file into OUTDIR, each in its own child process.

    Parameters
    ----------
    inputs : str, Path or sequence of them
        Files, directories (searched recursively) or glob patterns; a single
        str or Path is one input. A broken symbolic link among them is
        recorded as a failed input.
    outdir : str or Path
        Created if needed. Outputs go only here, named after their inputs
        (folder structure kept below a directory input), never over an input.
    jobs : int
        Files repaired at once on the local pool (ignored with ``scheduler``).
    resume : bool
        Skip inputs whose latest record in the report shows them finished
        with the same content hash and settings and whose output still
        exists; skipped inputs get no new line, the others replace their
        earlier line (the report is compacted to one line per input at the
        start and end of the run). Without it the report starts afresh.
    format : {"ply", "obj", "stl", "off", "glb"}
        Output format.
    report : str, Path or None
        JSON-lines report (default ``OUTDIR/meshfix-batch.jsonl``).
    scheduler : str or None
        Address of a running dask.distributed scheduler to submit to instead
        of the local pool.
    timeout : float or None
        Seconds the repair of one file may take (read, repair, write) before
        its child is killed. A warm child's start-up is not counted; it has
        its own bound, ``meshfix.batch.job.STARTUP_TIMEOUT``.
    max_memory : int or None
        Address-space limit per child in bytes (``RLIMIT_AS``), set once the
        child has started. On the local pool a limit under
        ``CHECK_MEMORY_BELOW`` is first compared with what a child measures
        to need, and refused (MeshError) when below it; elsewhere a child
        that cannot start under it fails its file with ``error_kind``
        ``"memory"``.
    resolution, method, target_faces, fill : passed to :func:`meshfix.pipeline.repair`,
        and checked up front by :func:`meshfix.pipeline.check_options`.
    **selection
        ``max_hole_edges``, ``max_hole_diameter``, ``max_hole_area``, ``fill_holes``, ``keep``: the
        selective-repair options of :func:`meshfix.pipeline.repair`, checked up front too; each
        file's record then has ``holes_left_open``.
    max_faces : int or None
        Inputs with more triangles fail without being parsed in full.
    weld : bool
        Weld bit-identical vertices on reading.
    isolation : {"warm", "fresh"}
        ``"warm"``: long-lived children run the files one after another and
        are replaced after any crash, timeout or memory failure, so no file
        pays the start-up; ``"fresh"``: a new process per file (see
        :mod:`meshfix.batch.jobs`).
    force : bool
        Write outputs that fail their certificate; without it such a file fails with ``error_kind``
        ``"certificate"`` and nothing is written for it (as :func:`meshfix.write_mesh` refuses).
    attributes : bool
        Carry each input's UVs, normals, colours, materials and PLY properties to an OBJ, PLY or
        GLB/glTF output through its repair's face map (see :func:`meshfix.attributes.carry_attributes`);
        the file's record then has ``attributes``, what was kept and what was dropped and why.
    progress : callable or None
        ``progress(stage, done, total)``: stage ``"hashing"``, then ``"repairing"``.

    Returns
    -------
    BatchResult

    Raises
    ------
    MeshError
        For bad options (a repair option that :func:`meshfix.pipeline.repair`
        would refuse, a memory limit too low for a child to start), inputs
        that do not exist, no mesh files at all, an OUTDIR that another batch
        is using, or an unreachable scheduler. A
        single bad file never raises: it is recorded as failed.

    Example
    -------
    >>> res = run_batch(["scans/"], "repaired", jobs=2, method="mc", resolution=96)  # doctest: +SKIP
    >>> res.ok, res.failed, res.skipped  # doctest: +SKIP
    (41, 2, 0)
    """
    t_start = time.perf_counter()
    if isinstance(inputs, (str, os.PathLike)):
        inputs = [inputs]  # one input, not a sequence of characters
    settings, limits = _check_options(
        jobs, format, timeout, max_memory, resolution, method, target_faces, max_faces, weld, fill, force, selection,
        attributes,
    )
    if isolation not in ISOLATION_MODES:
        raise OptionError("isolation", f"must be one of {', '.join(ISOLATION_MODES)}, got {isolation!r}")
    out = Path(outdir)
    if out.exists() and not out.is_dir():
        raise MeshError(f"{out}: exists and is not a folder")
    _refuse_inputs_in_outdir(inputs, out)
    files = expand_inputs(inputs, exclude=out)
    if not files:
        raise MeshError("no mesh files found in the inputs")
    if scheduler is None and limits.max_memory is not None and limits.max_memory < CHECK_MEMORY_BELOW:
        _check_startup_memory(limits.max_memory, _worker, settings)
    with contextlib.ExitStack() as stack:
        client = None
        if scheduler is not None:
            from meshfix.batch.dask import connect

            # Connect before anything is written, so that a bad address leaves no trace.
            client = stack.enter_context(connect(scheduler))
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise MeshError(f"{out}: cannot create the output folder: {exc.strerror or exc}") from None
        stack.enter_context(_OutdirLock(out))
        input_paths = {f.path for f in files}
        rels = output_names(files, fmt=format, outdir=out)
        outputs = [resolve_output(out, rel, input_paths) for rel in rels]
        report_path = Path(report) if report is not None else out / REPORT_NAME
        if report_path.resolve() in input_paths or report_path.resolve() in set(outputs):
            raise MeshError(f"{report_path}: the report cannot be an input or an output file")
        s_hash = settings_sha256(settings.as_dict())
        if resume:
            compact_report(report_path)  # a killed run may have left more than one line per input
        finished = finished_records(report_path) if resume else {}

        records: dict[int, dict] = {}
        todo: list[Job] = []
        with ReportWriter(report_path, append=resume) as writer:

            def record(index: int, rec: dict, *, write: bool = True) -> None:
                if write:
                    writer.write(rec)
                records[index] = rec

            for i, (f, target) in enumerate(zip(files, outputs)):
                if progress is not None:
                    progress("hashing", i, len(files))
                remove_temp_files(target)  # left by a run that was killed mid-write
                if f.path.is_symlink() and not f.path.exists():
                    record(i, _broken_link(f.path, s_hash))
                    continue
                try:
                    digest, size = file_sha256(f.path), f.path.stat().st_size
                except OSError as exc:
                    record(i, _unreadable(f.path, s_hash, exc))
                    continue
                job = Job(i, str(f.path), str(target), digest, size, s_hash)
                prev = finished.get(job.input)
                if (prev is not None and prev["input_sha256"] == digest and prev["settings_sha256"] == s_hash
                        and prev["output"] == job.output and target.is_file()):
                    record(i, _skipped(job, prev), write=False)  # its earlier line stays the record
                else:
                    todo.append(job)
            if progress is not None:
                progress("hashing", len(files), len(files))

            index_of = {job.input: job.index for job in todo}
            done = 0

            def on_record(rec: dict) -> None:
                nonlocal done
                record(index_of[rec["input"]], rec)
                done += 1
                if progress is not None:
                    progress("repairing", done, len(todo))

            if progress is not None:
                progress("repairing", 0, len(todo))
            if todo and client is not None:
                from meshfix.batch.dask import run_dask

                run_dask(todo, settings, limits, client=client, on_record=on_record, worker=_worker,
                         mode=isolation)
            elif todo:
                from meshfix.batch.local import run_local

                run_local(todo, settings, limits, workers=jobs, on_record=on_record, worker=_worker,
                          mode=isolation)
        if resume:
            compact_report(report_path)
    return BatchResult(
        records=tuple(records[i] for i in sorted(records)),
        outdir=out,
        report=report_path,
        elapsed=time.perf_counter() - t_start,
    )


def _check_options(jobs, fmt, timeout, max_memory, resolution, method, target_faces, max_faces, weld,
                   fill=None, force=False, selection=None, attributes=True):
    from meshfix.io import FLOAT32_FORMATS
    from meshfix.pipeline import check_options

    if int(jobs) < 1:
        raise OptionError("jobs", f"must be at least 1, got {jobs}")
    if fmt not in WRITE_FORMATS:
        raise OptionError("format", f"must be one of {', '.join(WRITE_FORMATS)}, got '{fmt}'")
    # The rules of meshfix.pipeline.repair itself, so that no option passes here and then fails every file.
    selection = dict(selection or {})
    unknown = sorted(set(selection) - set(SELECTION_OPTIONS) - set(SHEET_OPTIONS))
    if unknown:
        raise TypeError(f"run_batch() got unexpected keyword arguments: {', '.join(unknown)}")
    sheet_kw = {k: selection.pop(k) for k in SHEET_OPTIONS if k in selection}
    sel = check_options(resolution=resolution, method=method, target_faces=target_faces, fill=fill, **selection,
                        **sheet_kw)
    # only what differs from the defaults, so that earlier reports' settings hashes still match
    sheet_kw = {k: v for k, v in sheet_kw.items() if v is not None and not (k == "sheets" and v == "thicken")}
    if sel.limits_holes and fmt in FLOAT32_FORMATS:
        raise OptionError("format", f"must keep float64 coordinates (ply, obj or off) when holes may stay open, "
                                    f"got '{fmt}'")
    if timeout is not None and not timeout > 0:
        raise OptionError("timeout", f"must be a positive number of seconds, got {timeout}")
    if max_memory is not None and not max_memory > 0:
        raise OptionError("max_memory", f"must be a positive number of bytes, got {max_memory}")
    if max_faces is not None and int(max_faces) < 1:
        raise OptionError("max_faces", f"must be at least 1, got {max_faces}")
    settings = Settings(
        resolution=int(resolution),
        method=method,
        target_faces=None if target_faces is None else int(target_faces),
        fill=fill,
        max_faces=None if max_faces is None else int(max_faces),
        weld=bool(weld),
        format=fmt,
        force=bool(force),
        selection=tuple(sel.as_dict().items()) if sel.active else None,
        attributes=bool(attributes),
        sheets=tuple(sorted(sheet_kw.items())) or None,
    )
    return settings, Limits(timeout=timeout, max_memory=None if max_memory is None else int(max_memory))


SELECTION_OPTIONS = ("max_hole_edges", "max_hole_diameter", "max_hole_area", "fill_holes", "keep")
"""The selective-repair keywords of :func:`run_batch` (those of :func:`meshfix.pipeline.repair`)."""

SHEET_OPTIONS = ("sheets", "thickness")
"""The thin-sheet keywords of :func:`run_batch` (those of :func:`meshfix.pipeline.repair`, issue 20)."""


def _refuse_inputs_in_outdir(inputs, out: Path) -> None:
    """An input folder that is OUTDIR or inside it would find nothing (OUTDIR's contents are never
    inputs, so that a rerun does not repair its own outputs): say so, instead of "no mesh files"."""
    outdir = out.resolve()
    for item in inputs:
        p = Path(os.fspath(item))
        if p.is_dir() and p.resolve().is_relative_to(outdir):
            raise MeshError(f"{p}: the input folder is inside the output folder {out} (whose files are "
                            "never inputs); name another -o")


def _check_startup_memory(max_memory: int, worker, settings: Settings) -> None:
    from meshfix.batch.memory import too_low_to_start
    from meshfix.batch.warm import startup_address_space

    need = startup_address_space(worker, settings)
    if need is not None and need >= max_memory:
        raise MeshError(too_low_to_start(need, max_memory))


class _OutdirLock:
    """An exclusive ``flock`` on OUTDIR's lock file, so two batches never clean each other's temp files."""

    def __init__(self, outdir: Path):
        self.path = outdir / LOCK_NAME

    def __enter__(self):
        self.fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(self.fd)
            raise MeshError(f"{self.path.parent}: another meshfix batch is writing here") from None
        return self

    def __exit__(self, *exc):
        fcntl.flock(self.fd, fcntl.LOCK_UN)
        os.close(self.fd)


def _skipped(job: Job, prev: dict) -> dict:
    keep = ("input_faces", "input_vertices", "output_faces", "output_vertices", "certified", "certificate", "repair")
    return {
        "input": job.input,
        "output": job.output,
        "status": "skipped",
        "error": None,
        "error_kind": None,
        "input_sha256": job.input_sha256,
        "input_bytes": job.input_bytes,
        "settings_sha256": job.settings_sha256,
        **{k: prev.get(k) for k in keep},
        "timings": {},
        "finished_at": prev.get("finished_at"),
    }


def _broken_link(path: Path, s_hash: str) -> dict:
    try:
        target = os.readlink(path)
    except OSError:
        target = "?"
    return _input_failure(path, s_hash, f"{path}: broken symbolic link (its target {target} does not exist)")


def _now() -> str:
    from datetime import datetime, timezone

    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def _unreadable(path: Path, s_hash: str, exc: OSError) -> dict:
    return _input_failure(path, s_hash, f"{path}: cannot read: {exc.strerror or exc}")


def _input_failure(path: Path, s_hash: str, error: str) -> dict:
    """The record of an input that could not even be read (kind ``input``)."""
    return {
        "input": str(path),
        "output": None,
        "status": "failed",
        "error": error,
        "error_kind": "input",
        "input_sha256": None,
        "input_bytes": None,
        "settings_sha256": s_hash,
        "timings": {},
        "finished_at": _now(),
    }

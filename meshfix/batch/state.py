"""What a batch remembers: the JSON-lines report, content hashes and resume.

The report holds one JSON object per line, and **one line per input**: the
latest outcome of that input's repair (``ok`` or ``failed``). Records are
appended as files finish, each with a single ``write``, flushed and fsynced,
so a run killed at any moment keeps every finished record; at worst the last
line is cut short, and the reader skips lines that do not parse. A file that
``--resume`` skips gets no new line: its earlier record still describes its
output. When a run ends (and when a resumed run starts, in case the one before
it was killed), the report is compacted atomically (a temporary file, then a
rename) to the latest record per input, so an input that failed and was then
repaired keeps only the record of its repair. Readers
(:func:`latest_records`, ``--resume``, :meth:`meshfix.batch.BatchResult.from_report`)
use the latest record per input in any case, so a report left with more lines
by a killed run reads the same.

``--resume`` trusts the latest record of an input when it finished, its
SHA-256, settings hash and output name all match, no later record of another
input names the same output, and the output file still exists.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from pathlib import Path

import numpy as np

REPORT_NAME = "meshfix-batch.jsonl"
"""Default report file, inside OUTDIR."""

HASH_CHUNK = 1 << 20
"""Bytes read at a time while hashing an input."""

FINISHED = ("ok", "skipped")
"""Record statuses that mean the output is done."""


def file_sha256(path) -> str:
    """Hex SHA-256 of a file's bytes.

    Example
    -------
    >>> file_sha256("examples/torus_holes.obj")  # doctest: +SKIP
    '5b0e...'
    """
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while chunk := fh.read(HASH_CHUNK):
            h.update(chunk)
    return h.hexdigest()


def settings_sha256(settings: dict) -> str:
    """Hex SHA-256 of the settings that change an output (canonical JSON, sorted keys)."""
    text = json.dumps(jsonable(settings), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def jsonable(obj):
    """``obj`` with numpy values turned into Python ones and non-finite floats into None.

    The report must stay strict JSON (no NaN or Infinity) so that any reader can load it.
    """
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return jsonable(obj.item())
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, (str, int, bool)) or obj is None:
        return obj
    if isinstance(obj, Path):
        return str(obj)
    return str(obj)


class ReportWriter:
    """Append records to a JSON-lines file, one durable line per record.

    Parameters
    ----------
    path : Path
    append : bool
        Keep the existing lines (resume); otherwise start the file afresh.
    """

    def __init__(self, path, *, append: bool):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh = open(self.path, "ab" if append else "wb")  # closed in close()
        if append and self._fh.tell() > 0 and not _ends_with_newline(self.path):
            # A killed run can leave a cut line; start the next record on a line of its own.
            self._write(b"\n")

    def write(self, record: dict) -> None:
        line = json.dumps(jsonable(record), ensure_ascii=False, allow_nan=False) + "\n"
        self._write(line.encode())

    def _write(self, data: bytes) -> None:
        self._fh.write(data)
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self) -> None:
        self._fh.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def read_report(path) -> list[dict]:
    """All records in a report, skipping lines that are empty or do not parse."""
    p = Path(path)
    if not p.exists():
        return []
    records = []
    with open(p, "rb") as fh:
        for line in fh:
            try:
                rec = json.loads(line)
            except ValueError:  # a line cut short by a kill
                continue
            if isinstance(rec, dict):
                records.append(rec)
    return records


def latest_records(path) -> dict[str, dict]:
    """The latest record of each input in a report, keyed by its ``input`` path.

    Ordered by the position of each input's latest line. Records without an
    ``input`` are ignored.

    Example
    -------
    >>> latest_records("repaired/meshfix-batch.jsonl")["/data/a.obj"]["status"]  # doctest: +SKIP
    'ok'
    """
    latest: dict[str, dict] = {}
    for rec in read_report(path):
        key = rec.get("input")
        if not isinstance(key, str):
            continue
        latest.pop(key, None)  # re-insert, so the order follows the latest line
        latest[key] = rec
    return latest


def finished_records(path) -> dict[str, dict]:
    """The inputs whose latest record says their output is done, keyed by ``input``.

    A record is left out when its status is not finished (``ok`` or
    ``skipped``), when it lacks its hashes or output, or when a later record
    of another input names the same output file (that file was overwritten).
    """
    latest = latest_records(path)
    last_writer: dict[str, str] = {}
    for inp, rec in latest.items():  # in order of the latest lines: later writers win
        if rec.get("output"):
            last_writer[rec["output"]] = inp
    done = {}
    for inp, rec in latest.items():
        if rec.get("status") not in FINISHED:
            continue
        if None in (rec.get("input_sha256"), rec.get("settings_sha256"), rec.get("output")):
            continue
        if last_writer.get(rec["output"]) != inp:
            continue
        done[inp] = rec
    return done


def compact_report(path) -> int:
    """Rewrite a report atomically to the latest record per input; returns the number of lines kept.

    Lines cut short by a kill are dropped. A missing report is left missing.
    """
    from meshfix.io import atomic_write_bytes

    p = Path(path)
    if not p.exists():
        return 0
    latest = latest_records(p)
    data = "".join(json.dumps(jsonable(r), ensure_ascii=False, allow_nan=False) + "\n" for r in latest.values())
    atomic_write_bytes(p, data.encode())
    return len(latest)


def _ends_with_newline(path: Path) -> bool:
    with open(path, "rb") as fh:
        fh.seek(-1, os.SEEK_END)
        return fh.read(1) == b"\n"

"""The JSON-lines report and the resume keys of ``meshfix batch``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from meshfix.batch.jobs import Settings
from meshfix.batch.state import (
    ReportWriter,
    file_sha256,
    finished_records,
    jsonable,
    read_report,
    settings_sha256,
)


def _rec(status, h="h1", s="s1", out="/o/a.ply", **kw):
    return {"input_sha256": h, "settings_sha256": s, "output": out, "status": status, **kw}


def test_records_round_trip_as_strict_json(tmp_path):
    """Every record is one line of strict JSON: numpy values become numbers, NaN and inf become null."""
    p = tmp_path / "r.jsonl"
    with ReportWriter(p, append=False) as w:
        w.write(_rec("ok", faces=np.int64(12), area=np.float32(0.5), bad=float("inf"), arr=np.arange(3)))
        w.write(_rec("failed", h="h2", error="x\ny"))
    lines = p.read_text().splitlines()
    assert len(lines) == 2
    first = json.loads(lines[0])
    assert first["faces"] == 12 and first["area"] == 0.5 and first["bad"] is None and first["arr"] == [0, 1, 2]
    assert json.loads(lines[1])["error"] == "x\ny"


def test_cut_last_line_is_skipped_and_next_record_starts_clean(tmp_path):
    """A line cut by a kill is ignored by the reader, and appending after it does not glue records together."""
    p = tmp_path / "r.jsonl"
    p.write_text(json.dumps(_rec("ok")) + "\n" + '{"input_sha256": "h2", "stat')
    assert len(read_report(p)) == 1
    with ReportWriter(p, append=True) as w:
        w.write(_rec("ok", h="h3"))
    assert [r["input_sha256"] for r in read_report(p)] == ["h1", "h3"]


def test_fresh_report_replaces_old_lines(tmp_path):
    """Without resume the report starts empty."""
    p = tmp_path / "r.jsonl"
    p.write_text(json.dumps(_rec("ok")) + "\n")
    with ReportWriter(p, append=False) as w:
        w.write(_rec("ok", h="h9"))
    assert [r["input_sha256"] for r in read_report(p)] == ["h9"]


def test_finished_records_latest_state_wins(tmp_path):
    """A later failure of the same key cancels an earlier success; skipped counts as finished."""
    p = tmp_path / "r.jsonl"
    with ReportWriter(p, append=False) as w:
        w.write(_rec("ok", h="a"))
        w.write(_rec("failed", h="a"))
        w.write(_rec("ok", h="b"))
        w.write(_rec("skipped", h="c"))
        w.write(_rec("failed", h="d"))
        w.write({"status": "ok"})  # no keys: ignored
    done = finished_records(p)
    assert sorted(k[0] for k in done) == ["b", "c"]


@pytest.mark.parametrize(
    "change",
    [{"resolution": 128}, {"method": "mc"}, {"target_faces": 1000}, {"max_faces": 10}, {"weld": False},
     {"format": "obj"}],
)
def test_every_setting_changes_the_settings_hash(change):
    """Two settings that differ in anything that changes an output have different hashes."""
    base = Settings()
    other = Settings(**{**base.__dict__, **change})
    assert settings_sha256(base.as_dict()) != settings_sha256(other.as_dict())
    assert settings_sha256(base.as_dict()) == settings_sha256(Settings().as_dict())


def test_file_hash_is_content_hash(tmp_path):
    """Equal bytes give equal hashes wherever the file is; one changed byte changes it."""
    a, b = tmp_path / "a.bin", tmp_path / "b.bin"
    data = bytes(range(256)) * 5000
    a.write_bytes(data)
    b.write_bytes(data)
    assert file_sha256(a) == file_sha256(b)
    b.write_bytes(data[:-1] + b"\x00")
    assert file_sha256(a) != file_sha256(b)


def test_jsonable_handles_nesting():
    """Nested tuples, dicts with non-string keys and numpy booleans become plain JSON values."""
    out = jsonable({1: (np.bool_(True), {"x": np.float64("nan")})})
    assert out == {"1": [True, {"x": None}]}
    json.dumps(out, allow_nan=False)

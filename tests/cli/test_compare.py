"""``meshfix compare``: both methods per resolution, markdown + JSON + PNG."""

from __future__ import annotations

import json

from meshfix import synthetic
from meshfix.cli import main
from meshfix.io import write_mesh


def test_compare_writes_table_and_plot(tmp_path, holey_sphere, sphere, capsys):
    """Every (N, method) row is there with a certificate and distances; the PNG is a real image."""
    src, ref = tmp_path / "holey.obj", tmp_path / "clean.off"
    write_mesh(src, holey_sphere)
    write_mesh(ref, sphere)
    out = tmp_path / "cmp"
    code = main(["compare", str(src), "--reference", str(ref), "--resolutions", "16,24", "-o", str(out),
                 "--samples", "2000", "-q"])
    assert code == 0
    result = json.loads((out / "compare.json").read_text())
    assert [(r["resolution"], r["method"]) for r in result["rows"]] == [
        (None, "exact"), (16, "harnack"), (16, "mc"), (24, "harnack"), (24, "mc")]
    assert all(r["certified"] and r["chamfer"] < 0.05 for r in result["rows"])
    md = (out / "compare.md").read_text()
    assert md.count("\n| 16 |") == 2 and md.count("\n| - | exact |") == 1 and "Chamfer" in md
    png = (out / "compare.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    assert "wrote" in capsys.readouterr().out


def test_compare_without_reference_uses_input(tmp_path, capsys):
    """Without --reference the distances are measured against the input surface."""
    src = tmp_path / "cube.obj"
    write_mesh(src, synthetic.cube())
    assert main(["compare", str(src), "--resolutions", "12", "--methods", "harnack", "-o",
                 str(tmp_path / "o"), "--samples", "1000", "-q"]) == 0
    result = json.loads((tmp_path / "o" / "compare.json").read_text())
    assert result["distances_against"] == "input" and len(result["rows"]) == 1


def test_compare_bad_resolutions(tmp_path, capsys):
    """A malformed --resolutions list is one error line, exit code 1."""
    src = tmp_path / "cube.obj"
    write_mesh(src, synthetic.cube())
    assert main(["compare", str(src), "--resolutions", "64,abc", "-q"]) == 1
    assert "resolutions" in capsys.readouterr().err

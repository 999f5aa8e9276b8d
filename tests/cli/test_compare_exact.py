"""``meshfix compare --methods exact,...``: the exact method beside the grid methods."""

from __future__ import annotations

import json

from meshfix import synthetic
from meshfix.cli import main
from meshfix.io import write_mesh


def test_exact_row_is_closer_and_smaller_than_the_grid(tmp_path, capsys):
    """A cube missing one side: the exact row has fewer faces and a smaller Chamfer to the cube than harnack."""
    V, F = synthetic.cube()
    src, ref = tmp_path / "open.obj", tmp_path / "cube.obj"
    write_mesh(src, (V, F[~(V[F][:, :, 0] == -0.5).all(axis=1)]))
    write_mesh(ref, (V, F))
    out = tmp_path / "cmp"
    assert main(["compare", str(src), "--reference", str(ref), "--resolutions", "16", "--methods",
                 "exact,harnack", "-o", str(out), "--samples", "2000", "-q"]) == 0
    rows = {r["method"]: r for r in json.loads((out / "compare.json").read_text())["rows"]}
    assert rows["exact"]["resolution"] is None and rows["exact"]["certified"]
    assert rows["exact"]["faces"] < rows["harnack"]["faces"]
    assert rows["exact"]["chamfer"] < 1e-9 < rows["harnack"]["chamfer"]
    assert (out / "compare.png").read_bytes()[:4] == b"\x89PNG"


def test_unknown_method_is_one_line_error(tmp_path, capsys):
    """--methods with a name compare does not know is one error line, exit code 1."""
    src = tmp_path / "cube.obj"
    write_mesh(src, synthetic.cube())
    assert main(["compare", str(src), "--methods", "exact,voxel", "-q"]) == 1
    assert "--methods" in capsys.readouterr().err

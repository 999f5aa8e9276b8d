"""The guards: every input out of a function's reach is one clear error line (or a correct result),
never a traceback, a picture of the wrong thing, or a run that does not end."""

from __future__ import annotations

import numpy as np
import pytest

from meshfix import synthetic
from meshfix.cli import main
from meshfix.errors import MeshError, OptionError
from meshfix.io import read_mesh, write_mesh
from meshfix.trace import HypersphericalHarmonic, orbit_camera, render_function
from meshfix.trace.render_budget import RENDER_STEPS_LIMIT, check_render_budget


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("meshfix: error: "), err
    assert "Traceback" not in err[0]
    return err[0]


@pytest.mark.parametrize("w", [0.0, 0.3, 0.75, 0.8, 2.0, 50.0])
def test_hsph_balls_cover_the_rendered_ball(w):
    """Every point of the rendered ball |x| <= radius gets a Harnack ball of positive radius on any
    slice w (the 4D domain grows with |w|), so no ray stops on the bounding sphere for want of one."""
    f = HypersphericalHarmonic(4, 2, 0, w=w)
    rng = np.random.default_rng(0)
    X = rng.normal(size=(2000, 3))
    X *= (rng.random(2000) ** (1 / 3) / np.linalg.norm(X, axis=1))[:, None]
    X[:20] /= np.linalg.norm(X[:20], axis=1)[:, None]  # and points on the bounding sphere itself
    assert (f.radius(X) > 0).all()


def test_hsph_slice_past_075_draws_the_level_set():
    """On the slice w = 0.8 the level set of H_{2,0,0} = z² + w² − x² − y² crosses the ball: the rays
    that hit, hit it (|h| small there), inside the ball, not on the bounding sphere."""
    f = HypersphericalHarmonic(2, 0, 0, w=0.8)
    r = render_function(f, orbit_camera(f.bounds, size=(48, 36)), max_steps=2000)
    hit = r.hits.hit
    assert hit.sum() > 50
    P = r.hits.position[hit]
    assert np.abs(f.value(P)).max() < 1e-3
    assert (np.linalg.norm(P, axis=1) < 0.999).mean() > 0.9


def test_hsph_far_slice_is_refused(capsys):
    """A slice far outside the ball (w = 1e200, where h overflows) is one error line."""
    with pytest.raises(MeshError, match="slice w=1e\\+200 is beyond"):
        HypersphericalHarmonic(4, 2, 0, w=1e200)
    assert main(["render", "--function", "hsph:4,2,0,1e200", "-o", "x.png", "-q"]) == 1
    assert "slice" in _one_error_line(capsys)


@pytest.mark.parametrize("fmt, text", [
    ("obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99999999999999999999\n"),
    ("off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 99999999999999999999\n"),
])
def test_face_index_past_int64_is_one_line(tmp_path, capsys, fmt, text):
    """A face index too large for int64 is a MeshError naming it, not an OverflowError."""
    p = tmp_path / f"big.{fmt}"
    p.write_text(text)
    with pytest.raises(MeshError, match="99999999999999999999"):
        read_mesh(p)
    assert main(["info", str(p)]) == 1
    assert "past any vertex count" in _one_error_line(capsys)


def test_render_budget_refuses_huge_images_and_endless_steps(tmp_path, capsys):
    """A 16384x16384 render (about 100 GiB) and 1e8 steps a ray are refused up front, one line each,
    nothing written; the largest size the message suggests passes."""
    with pytest.raises(OptionError, match="GiB"):
        check_render_budget(16384, 16384, 2000)
    out = tmp_path / "x.png"
    assert main(["render", "--function", "sph:2,0", "--size", "16384x16384", "-o", str(out), "-q"]) == 1
    assert "--size 16384x16384 needs about" in _one_error_line(capsys)
    assert main(["render", "--function", "sph:2,0", "--max-steps", "100000000", "-o", str(out), "-q"]) == 1
    assert f"--max-steps must be between 1 and {RENDER_STEPS_LIMIT}" in _one_error_line(capsys)
    assert not out.exists()
    check_render_budget(5350, 4013, RENDER_STEPS_LIMIT)


@pytest.mark.parametrize("spec", ["points:/dev/null", "polygon:/dev/null"])
def test_device_as_function_input(capsys, spec):
    """/dev/null as a function's file exists: the error says it is not a regular file, not "no such file"."""
    assert main(["render", "--function", spec, "-o", "x.png", "-q"]) == 1
    line = _one_error_line(capsys)
    assert "not a regular file" in line and "no such file" not in line


def test_single_triangle_bounds_no_solid(tmp_path, capsys):
    """A single triangle bounds no solid: one line saying so (not a list of failed checks), exit 3,
    no output."""
    src = write_mesh(tmp_path / "tri.obj", (np.eye(3), [[0, 1, 2]]))
    out = tmp_path / "o.ply"
    # --sheets drop: by default a lone triangle is a thin sheet, thickened into a shell (issue 20)
    assert main(["repair", str(src), "-o", str(out), "-q", "--sheets", "drop"]) == 3
    line = _one_error_line(capsys)
    assert "bounds no solid" in line and "edges_two_faces_opposite" not in line
    assert not out.exists()


def test_auto_far_from_origin_says_why_exact_failed(tmp_path, capsys):
    """At a 1e15 offset float64 resolves 0.125, so neither method can work; auto's error says why exact
    failed as well as why the grid cannot run."""
    V, F = synthetic.with_holes(*synthetic.icosphere(2))
    src = write_mesh(tmp_path / "far.ply", (V + 1e15, F))
    assert main(["repair", str(src), "-o", str(tmp_path / "o.ply"), "-q"]) == 1
    line = _one_error_line(capsys)
    assert "the exact method cannot repair this mesh (" in line and "resolves only" in line

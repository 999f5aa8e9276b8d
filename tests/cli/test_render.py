"""``meshfix render``, in-process through main() (meshio style)."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from meshfix import synthetic
from meshfix.cli import main
from meshfix.io import write_mesh
from meshfix.trace.rendering import BACKGROUND, FILL_COLOR


@pytest.fixture
def holey_obj(tmp_path):
    V, F = synthetic.remove_faces(*synthetic.icosphere(3), [[0.6, 0.6, 0.53]], 0.45)
    p = tmp_path / "holey.obj"
    write_mesh(p, (V, F))
    return p


def _orange(img):
    a = np.asarray(img).astype(int)
    target = (np.asarray(FILL_COLOR) * 255).astype(int)
    # orange at any brightness: red well above blue, hue of the fill colour
    return (a[..., 0] > 80) & (a[..., 0] - a[..., 2] > 60) & (np.abs(a[..., 1] * target[0] - a[..., 0] * target[1]) < 40 * target[0])


def test_render_mesh_with_fills(holey_obj, tmp_path, capsys):
    """A PNG of the requested size, background around the object, fills in orange, a one-line summary."""
    out = tmp_path / "img.png"
    depth = tmp_path / "d.npy"
    rc = main(["render", str(holey_obj), "-o", str(out), "--size", "64x48", "--view", "45,30",
               "--highlight-fills", "--depth", str(depth), "-q"])
    assert rc == 0
    img = Image.open(out)
    assert img.size == (64, 48) and img.mode == "RGB"
    a = np.asarray(img)
    assert (a[0, 0] == BACKGROUND).all()
    assert _orange(img).sum() > 20
    directions = np.load(depth)
    assert directions.shape == (48, 64) and np.isinf(directions[0, 0]) and np.isfinite(directions).sum() > 300
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 1 and "hit" in lines[0] and "fills" in lines[0] and "steps mean" in lines[0]


def test_render_without_highlight_has_no_orange(holey_obj, tmp_path):
    """Fills are drawn in the face colour unless --highlight-fills is given."""
    out = tmp_path / "img.png"
    assert main(["render", str(holey_obj), "-o", str(out), "--size", "64x48", "--view", "45,30", "-q"]) == 0
    assert _orange(Image.open(out)).sum() == 0


def test_render_stats_json(holey_obj, tmp_path, capsys):
    """--stats prints the summary, the termination reasons and the orientation report as JSON."""
    import json

    out = tmp_path / "img.png"
    assert main(["render", str(holey_obj), "-o", str(out), "--size", "32x24", "--stats", "-q"]) == 0
    cap = capsys.readouterr()
    stats = json.loads(cap.out)  # stdout is only the JSON, even with -q
    assert stats["rays"] == 32 * 24 and sum(stats["reasons"].values()) == 32 * 24
    assert "orientation" in stats
    assert "steps mean" in cap.err  # the summary line went to stderr


@pytest.mark.parametrize("spec", ["gyroid", "sph:2,1", "riemann:log", "riemann:root:3:im", "riemann:pow:3",
                                  "hsph:4,2,0", "hsph:3,-1,2,0.5"])
def test_render_functions(spec, tmp_path, capsys):
    """Harmonic functions render with some pixels hit and some background."""
    out = tmp_path / "f.png"
    assert main(["render", "--function", spec, "-o", str(out), "--size", "40x30", "-q"]) == 0
    a = np.asarray(Image.open(out))
    bg = (a == BACKGROUND).all(axis=2)
    assert 0.05 < 1 - bg.mean() < 0.95
    assert spec in capsys.readouterr().out


def test_render_polygon_and_points(tmp_path):
    """polygon:FILE and points:FILE read loops and oriented points."""
    th = np.linspace(0, 2 * np.pi, 30, endpoint=False)
    loops = tmp_path / "loop.txt"
    loops.write_text("\n".join(f"{np.cos(t)} {np.sin(t)} {0.3 * np.sin(2 * t)}" for t in th) + "\n")
    assert main(["render", "--function", f"polygon:{loops}", "-o", str(tmp_path / "p.png"),
                 "--size", "32x24", "-q"]) == 0
    import trimesh

    s = trimesh.creation.icosphere(1)
    pts = tmp_path / "pts.txt"
    np.savetxt(pts, np.hstack([s.triangles_center, s.face_normals, s.area_faces[:, None]]))
    assert main(["render", "--function", f"points:{pts}", "-o", str(tmp_path / "q.png"),
                 "--size", "32x24", "-q"]) == 0
    a = np.asarray(Image.open(tmp_path / "q.png"))
    assert (a != BACKGROUND).any(axis=2).sum() > 50


@pytest.mark.parametrize("argv,msg", [
    (["--size", "12by4"], "--size"),
    (["--view", "a,b"], "--view"),
    (["--function", "sph:9"], "sph"),
    (["--function", "nope"], "--function must be one of"),
    (["--function", ""], "riemann:NAME"),
    (["--function", " "], "hsph:L,M1,M2"),
    (["--function", "sph:100,0"], "limit 16"),
    (["--function", "riemann:tan"], "must be one of log"),
    (["--function", "riemann:pow:1000000"], "pow:N"),
    (["--function", "riemann:root:3:abs"], "riemann needs"),
    (["--function", "hsph:3,1,1"], "even"),
    (["--function", "hsph:200,0,0"], "limit"),
    (["--function", "hsph:2,0"], "hsph needs"),
    (["--depth", "d.txt"], ".npy"),
])
def test_bad_input_is_one_line_and_no_output(argv, msg, holey_obj, tmp_path, capsys):
    """Bad options: exit 1, one stderr line naming the problem, no PNG written."""
    out = tmp_path / "x.png"
    args = ["render"] + ([] if "--function" in argv else [str(holey_obj)]) + ["-o", str(out), "-q"] + argv
    assert main(args) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("meshfix: error:") and msg in err[0]
    assert not out.exists()


def test_missing_mesh_and_wrong_suffix(tmp_path, capsys):
    """A missing file or a non-PNG output is one error line and no file."""
    assert main(["render", str(tmp_path / "none.obj"), "-o", str(tmp_path / "x.png"), "-q"]) == 1
    assert "no such file" in capsys.readouterr().err
    assert main(["render", "--function", "gyroid", "-o", str(tmp_path / "x.jpg"), "-q"]) == 1
    assert ".png" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_an_output_may_not_overwrite_an_input(tmp_path, capsys):
    """--depth naming the point cloud (or -o naming the mesh) is refused before any work; the input is unchanged."""
    import trimesh

    s = trimesh.creation.icosphere(1)
    pts = tmp_path / "pts.npy"
    np.save(pts, np.hstack([s.triangles_center, s.face_normals, s.area_faces[:, None]]))
    before = pts.read_bytes()
    assert main(["render", "--function", f"points:{pts}", "-o", str(tmp_path / "a.png"), "--depth", str(pts),
                 "--size", "16x12", "-q"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "refusing to overwrite the input" in err[0]
    assert pts.read_bytes() == before and not (tmp_path / "a.png").exists()
    loops = tmp_path / "loops.png"  # read_loops takes any suffix
    loops.write_text("0 0 0\n1 0 0\n1 1 0.3\n0 1 0\n")
    assert main(["render", "--function", f"polygon:{loops}", "-o", str(loops), "-q"]) == 1
    assert "refusing to overwrite the input" in capsys.readouterr().err
    assert loops.read_text().startswith("0 0 0")


@pytest.mark.parametrize("which", ["dir", "proc", "nodir"])
def test_unwritable_outputs_fail_before_rendering(which, holey_obj, tmp_path, capsys, monkeypatch):
    """-o naming a folder, -o in /proc, --depth in a missing folder: one error line, and no tracing at all."""
    import meshfix.trace  # the CLI imports the renderers from it when it runs

    def boom(*a, **k):
        raise AssertionError("rendering started")

    monkeypatch.setattr(meshfix.trace, "render_mesh", boom)
    monkeypatch.setattr(meshfix.trace, "render_function", boom)
    out = tmp_path / "img.png"
    if which == "dir":
        out.mkdir()
        extra = []
    elif which == "proc":
        out = "/proc/meshfix-x.png"
        extra = []
    else:
        extra = ["--depth", str(tmp_path / "nodir" / "d.npy")]
    for argv in ([str(holey_obj)], ["--function", "gyroid"]):
        assert main(["render", *argv, "-o", str(out), *extra, "-q"]) == 1
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("meshfix: error:"), err
    assert not (tmp_path / "nodir").exists()


def test_riemann_spec_parsing():
    """riemann:NAME[:N][:re|im] builds the named surface, at the --level given (its box follows the level)."""
    from meshfix.cli.render import parse_function

    f = parse_function("riemann:root:3:im", level=0.25)
    assert (f.name, f.n, f.part, f.sheets, f.level) == ("root", 3, "im", 3, 0.25)
    assert parse_function("riemann:log").period == pytest.approx(2 * np.pi)
    assert parse_function("riemann:log:re").period is None
    assert parse_function("riemann:SQRT").sheets == 2
    g = parse_function("hsph:4,2,-2,0.5")
    assert (g.l, g.m1, g.m2, g.w, g.dim) == (4, 2, -2, 0.5, 4)


def test_fov_changes_the_image(tmp_path):
    """--fov is visible: a cube framed at 15° and at 80° differs in many pixels (the wide view is a
    close-up with strong perspective), and each fills most of the image's height."""
    V, F = synthetic.cube(2.0)
    mesh = tmp_path / "cube.ply"
    write_mesh(mesh, (V, F))
    masks, images = [], []
    for fov in (15, 80):
        out, depth = tmp_path / f"f{fov}.png", tmp_path / f"f{fov}.npy"
        assert main(["render", str(mesh), "-o", str(out), "--size", "80x60", "--fov", str(fov),
                     "--depth", str(depth), "-q"]) == 0
        masks.append(np.isfinite(np.load(depth)))
        images.append(np.asarray(Image.open(out)).astype(int))
    for m in masks:
        rows = np.flatnonzero(m.any(axis=1))
        assert rows[-1] - rows[0] + 1 >= 0.6 * 60
    assert (masks[0] != masks[1]).mean() > 0.03
    assert (np.abs(images[0] - images[1]).sum(axis=2) > 30).mean() > 0.05


def test_auto_up_and_forced_up(tmp_path):
    """A generated slab (2 x 4 x 0.5 along x, y, z) saved as PLY (no convention): --up auto takes its
    thin axis z as up, so seen from the side it is wide and flat; --up y forces y, and its 4-long side
    stands vertical."""
    V, F = synthetic.cube(1.0)
    V = V * [2.0, 4.0, 0.5]  # thin along z: auto takes z up, like a slab lying on a table
    mesh = tmp_path / "slab.ply"
    write_mesh(mesh, (V, F))
    spans = {}
    for up in ("auto", "y"):
        depth = tmp_path / f"{up}.npy"
        assert main(["render", str(mesh), "-o", str(tmp_path / f"{up}.png"), "--size", "60x60", "--up", up,
                     "--view", "0,10", "--depth", str(depth), "-q"]) == 0
        m = np.isfinite(np.load(depth))
        rows, cols = np.flatnonzero(m.any(axis=1)), np.flatnonzero(m.any(axis=0))
        spans[up] = (rows[-1] - rows[0] + 1, cols[-1] - cols[0] + 1)
    # seen from the side with z up, the slab is wide and flat; with y up, the 4-long side is vertical
    assert spans["auto"][0] < 0.5 * spans["auto"][1]
    assert spans["y"][0] > spans["y"][1]

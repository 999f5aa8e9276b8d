"""Input expansion and output naming of ``meshfix batch``."""

from __future__ import annotations

import os
from pathlib import Path, PurePosixPath

import pytest

from meshfix import synthetic
from meshfix.batch.inputs import InputFile, expand_inputs, output_names, resolve_output
from meshfix.errors import MeshError
from meshfix.io import write_mesh


def _touch(p: Path, mesh=None) -> Path:
    p.parent.mkdir(parents=True, exist_ok=True)
    write_mesh(p, mesh or synthetic.cube())
    return p


def test_directories_recurse_and_keep_only_mesh_files(tmp_path):
    """A directory input yields every mesh file below it (any depth, any case of extension), sorted, and nothing else."""
    d = tmp_path / "data"
    _touch(d / "b.obj")
    _touch(d / "a" / "deep" / "c.off")
    (d / "notes.txt").write_text("not a mesh")
    (d / "upper.STL").write_bytes((d / "b.obj").read_bytes())  # content irrelevant here
    files = expand_inputs([d])
    # os.walk order: a folder's own files (sorted) before its subfolders.
    assert [str(f.rel) for f in files] == ["b.obj", "upper.STL", "a/deep/c.off"]
    assert all(f.path.is_absolute() for f in files)


def test_explicit_files_kept_whatever_the_extension(tmp_path):
    """A file named explicitly is kept even when it is not a mesh, so its failure is reported."""
    t = tmp_path / "notes.txt"
    t.write_text("x")
    files = expand_inputs([t])
    assert [f.path for f in files] == [t.resolve()]


def test_glob_keeps_structure_below_fixed_prefix(tmp_path):
    """`dir/**/*.obj` matches recursively and names relative to `dir`."""
    _touch(tmp_path / "g" / "x.obj")
    _touch(tmp_path / "g" / "s" / "y.obj")
    _touch(tmp_path / "g" / "s" / "z.off")
    files = expand_inputs([str(tmp_path / "g" / "**" / "*.obj")])
    assert sorted(str(f.rel) for f in files) == ["s/y.obj", "x.obj"]


def test_missing_inputs_raise(tmp_path):
    """A path that does not exist and a glob with no matches are errors before any work."""
    with pytest.raises(MeshError, match="no such file"):
        expand_inputs([tmp_path / "nope.obj"])
    with pytest.raises(MeshError, match="matches no mesh files"):
        expand_inputs([str(tmp_path / "*.obj")])


def test_duplicates_once_and_outdir_excluded(tmp_path):
    """A file reached twice is kept once; files under OUTDIR are not picked up from a parent directory."""
    a = _touch(tmp_path / "a.obj")
    _touch(tmp_path / "out" / "a.ply")
    files = expand_inputs([a, tmp_path, str(tmp_path / "*.obj")], exclude=tmp_path / "out")
    assert [f.path for f in files] == [a.resolve()]


def _inp(path, rel) -> InputFile:
    return InputFile(Path(path), PurePosixPath(rel))


@pytest.mark.parametrize(
    "rel",
    ["../../etc/passwd.obj", "..", "../x/../../y.obj", ".hidden.obj", "...obj", "a\\..\\b.obj",
     "con:trol\x01\n.obj", "   .obj", "sub/../../up.obj"],
)
def test_names_never_escape(tmp_path, rel):
    """Whatever the relative name holds, the output stays strictly inside OUTDIR, visible, with the format extension."""
    parts = PurePosixPath(*[p for p in rel.split("/") if p])  # as the walk could produce it
    (name,) = output_names([_inp(tmp_path / "in.obj", parts)], fmt="ply")
    assert all(part not in ("", ".", "..") and not part.startswith(".") for part in name.parts)
    assert name.suffix == ".ply"
    out = resolve_output(tmp_path / "out", name, set())
    assert out.is_relative_to((tmp_path / "out").resolve()) and out != (tmp_path / "out").resolve()


def test_collisions_get_stable_distinct_names(tmp_path):
    """Inputs that would share a name get distinct names, the same whatever order they come in."""
    items = [
        _inp(tmp_path / "a.obj", "a.obj"),
        _inp(tmp_path / "a.stl", "a.stl"),
        _inp(tmp_path / "x" / "A.off", "A.off"),  # collides case-insensitively
        _inp(tmp_path / "b.obj", "b.obj"),
    ]
    names = output_names(items, fmt="ply")
    assert len({str(n).casefold() for n in names}) == 4
    assert names[3] == PurePosixPath("b.ply")  # no collision, no tag
    reversed_names = output_names(items[::-1], fmt="ply")[::-1]
    assert names == reversed_names


def test_tagged_name_meeting_a_real_name_is_numbered(tmp_path):
    """An input literally named like a tagged collision name still gets a unique output."""
    items = [_inp(tmp_path / "a.obj", "a.obj"), _inp(tmp_path / "a.stl", "a.stl")]
    tagged = output_names(items, fmt="ply")[0]
    items.append(_inp(tmp_path / f"{tagged.stem}.off", f"{tagged.stem}.off"))
    names = output_names(items, fmt="ply")
    assert len(set(names)) == 3


def test_output_never_names_an_input(tmp_path):
    """With OUTDIR holding the inputs and the same format, outputs get other names than the inputs."""
    a = _touch(tmp_path / "a.ply")
    files = expand_inputs([a])
    (name,) = output_names(files, fmt="ply", outdir=tmp_path)
    assert (tmp_path / name).resolve() != a.resolve()
    with pytest.raises(MeshError, match="input file"):
        resolve_output(tmp_path, PurePosixPath("a.ply"), {a.resolve()})


def test_symlink_out_of_outdir_refused(tmp_path):
    """A folder inside OUTDIR that links elsewhere cannot carry outputs out of OUTDIR."""
    (tmp_path / "out").mkdir()
    (tmp_path / "elsewhere").mkdir()
    os.symlink(tmp_path / "elsewhere", tmp_path / "out" / "sub")
    with pytest.raises(MeshError, match="leave"):
        resolve_output(tmp_path / "out", PurePosixPath("sub/a.ply"), set())


def test_unicode_and_spaces_kept(tmp_path):
    """Readable names stay readable: spaces and non-ASCII letters survive, in NFC form."""
    (name,) = output_names([_inp(tmp_path / "x", "my scan/Ku\u0308he 形状.obj")], fmt="obj")
    assert str(name) == "my scan/K\u00fche 形状.obj"

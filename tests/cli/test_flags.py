"""The flags agree across commands: -o/--output everywhere, repair options wherever a command repairs,
units in the names, and options out of range refused with one line before any work."""

from __future__ import annotations

import math

import pytest

from meshfix import synthetic
from meshfix.cli import build_parser, main
from meshfix.errors import OptionError
from meshfix.io import write_mesh
from meshfix.pipeline import check_options


@pytest.mark.parametrize("flag", ["-o", "--output", "--outdir"])
def test_batch_output_flag_names(flag):
    """batch's output folder is -o/--output like every other command; --outdir is the same option."""
    args = build_parser().parse_args(["batch", "in", flag, "out"])
    assert args.outdir == "out"


@pytest.mark.parametrize("flag", ["--max-memory-gib", "--max-memory"])
def test_batch_memory_in_gib_by_name(flag):
    """--max-memory-gib names its unit; --max-memory is the same option."""
    assert build_parser().parse_args(["batch", "in", "-o", "out", flag, "3"]).max_memory == 3.0


@pytest.mark.parametrize("command", [["batch", "in", "-o", "out"], ["compare", "in"], ["repair", "in", "-o", "o.ply"]])
def test_repair_options_wherever_a_command_repairs(command):
    """repair, batch and compare all take --fill and --target-faces."""
    args = build_parser().parse_args([*command, "--fill", "sheet", "--target-faces", "500"])
    assert args.fill == "sheet" and args.target_faces == 500


def test_winding_accuracy_does_not_clash_with_repair_method():
    """winding's fast|exact is --accuracy (--method, the old name, still parses to it)."""
    p = build_parser()
    assert p.parse_args(["winding", "m.obj", "--points", "q.npy", "-o", "w.npy", "--accuracy", "exact"]).accuracy == "exact"
    assert p.parse_args(["winding", "m.obj", "--points", "q.npy", "-o", "w.npy", "--method", "exact"]).accuracy == "exact"


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, 2.5, "many", 3])
def test_target_faces_out_of_range_is_an_option_error(value):
    """target_faces that is not a finite whole number >= 4 is an OptionError naming it (never a raw
    ValueError or OverflowError from int())."""
    with pytest.raises(OptionError, match="target_faces must be an integer >= 4"):
        check_options(resolution=64, method="auto", target_faces=value)


def test_fill_checked_for_every_method():
    """fill="bogus" is the same OptionError whichever method would run."""
    for method in ("auto", "exact", "harnack", "mc"):
        with pytest.raises(OptionError, match="fill must be one of"):
            check_options(resolution=64, method=method, target_faces=None, fill="bogus")


@pytest.fixture
def folder(tmp_path):
    d = tmp_path / "in"
    d.mkdir()
    write_mesh(d / "cube.obj", synthetic.cube())
    return d


def test_batch_into_its_input_folder_says_so(folder, capsys):
    """batch DIR -o DIR is one line saying the inputs are inside the output folder, not "no mesh files"."""
    assert main(["batch", str(folder), "-o", str(folder), "-q"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "inside the output folder" in err[0]


def test_batch_uncreatable_outdir_is_one_line(folder, capsys):
    """An OUTDIR that cannot be made (under /proc) is one line naming it, no raw FileNotFoundError."""
    assert main(["batch", str(folder), "-o", "/proc/meshfix-no/out", "-q"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot create the output folder" in err[0] and "FileNotFoundError" not in err[0]


def test_batch_runs_with_fill(folder, tmp_path):
    """--fill reaches the batch's settings: the same file run with sheet and with fair fills has two
    settings hashes (so --resume does not skip one for the other), and both repairs succeed."""
    from meshfix.batch import run_batch

    a = run_batch([folder], tmp_path / "a", method="exact", fill="sheet", isolation="fresh")
    b = run_batch([folder], tmp_path / "b", method="exact", fill="fair", isolation="fresh")
    assert a.ok == b.ok == 1
    assert a.records[0]["settings_sha256"] != b.records[0]["settings_sha256"]


def test_batch_report_to_stdout_is_refused(folder, tmp_path, capsys):
    """batch's --report is a file it appends to: '-' is one error line, no file named '-'."""
    assert main(["batch", str(folder), "-o", str(tmp_path / "out"), "--report", "-", "-q"]) == 1
    assert "--report -" in capsys.readouterr().err and not (tmp_path / "-").exists()

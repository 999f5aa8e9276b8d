"""The first-run note and plain progress lines: a slow first run or a long batch says why, even with -q."""

from __future__ import annotations

import io

import numba
import pytest

from meshfix.cli._common import compile_message, plain_progress, progress_bar
from meshfix.kernels import GROUPS, kernel_group


def _kernel_in(module: str):
    """A fresh numba kernel whose Python function claims to live in ``module``."""
    def bump(x):
        return x + 1

    bump.__module__ = module
    return numba.njit(bump)


@pytest.mark.parametrize("quiet", [True, False])
def test_first_compile_of_each_group_is_announced_once(capsys, quiet):
    """Invariant: inside progress_bar, with -q or not, the first real compile of a kernel of each
    group prints that group's note (with its estimate) once on stderr; a second kernel of the same
    group, a cached call, and a kernel outside meshfix's groups print nothing more."""
    exact = _kernel_in("meshfix.winding.orient")
    exact2 = _kernel_in("meshfix.extract.certify")
    grid = _kernel_in("meshfix.extract.sparse")
    outside = _kernel_in("tests.cli.test_first_run")
    with progress_bar(quiet=quiet):
        exact(1)
        exact(2)  # compiled already
        exact2(1.5)  # same group
        grid(1)
        outside(1)
    err = capsys.readouterr().err
    assert err.count(compile_message(kernel_group("meshfix.winding.orient"))) == 1
    assert err.count(compile_message(kernel_group("meshfix.extract.sparse"))) == 1
    assert err.count("meshfix: compiling") == 2
    with progress_bar(quiet=quiet):
        exact(3)  # loaded, no compile
    assert "compiling" not in capsys.readouterr().err


def test_every_group_gives_an_estimate():
    """Invariant: each kernel group's note names what uses it and a positive estimate in seconds."""
    for g in GROUPS:
        msg = compile_message(g)
        assert g.what in msg and g.estimate > 0 and f"about {g.estimate:.0f} s" in msg


def test_plain_progress_lines_are_throttled():
    """Invariant: plain progress prints a stage's first update, then at most one line per `every`
    seconds, and always its completion, once."""
    now = [0.0]
    out = io.StringIO()
    report = plain_progress(out, every=10.0, clock=lambda: now[0])
    for i in range(100):
        now[0] = i * 0.5  # 50 s of updates, one every half second
        report("repairing", i, 100)
    report("repairing", 100, 100)
    report("repairing", 100, 100)  # a repeated completion prints nothing
    lines = out.getvalue().splitlines()
    assert lines[0].startswith("meshfix: repairing 0/100")
    assert lines[-1].startswith("meshfix: repairing 100/100")
    assert 5 <= len(lines) <= 7  # 0 s, 10, 20, 30, 40 s and the end


def test_batch_prints_progress_lines_when_stderr_is_not_a_terminal(tmp_path, capsys):
    """Invariant: `meshfix batch` with stderr not a terminal (captured here) prints plain progress
    lines, hashing and repairing, with the finished count, instead of nothing until the end."""
    from meshfix import synthetic
    from meshfix.cli import main
    from meshfix.io import write_mesh

    for i in range(2):
        write_mesh(tmp_path / f"c{i}.obj", synthetic.cube())
    code = main(["batch", str(tmp_path / "c0.obj"), str(tmp_path / "c1.obj"), "-o", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 0, err
    assert "meshfix: hashing 2/2" in err
    assert "meshfix: repairing 2/2" in err


def test_count_compiles_counts_real_compiles_of_meshfix_kernels():
    """Invariant: count_compiles counts numba's real compiles of kernels in meshfix's groups and
    names their groups; a call that needs no compile and a kernel outside the groups count nothing."""
    from meshfix.kernels import count_compiles

    k = _kernel_in("meshfix.extract.sparse")
    outside = _kernel_in("tests.cli.test_first_run")
    with count_compiles() as c:
        k(1)
        k(2)
        outside(1)
    assert c.count == 1 and c.groups == {"grid"}
    with count_compiles() as c:
        k(3)
    assert c.count == 0 and c.groups == set()


def test_batch_totals_say_which_workers_compiled(tmp_path, capsys):
    """Invariant: the batch totals count the records whose child compiled kernels in its start-up
    and sum those start-ups, and the summary prints a 'kernels' row only then."""
    from meshfix.batch import BatchResult
    from meshfix.cli.batch import _print_summary

    base = {"status": "ok", "certified": True, "input_faces": 4, "output_faces": 4}
    recs = (dict(base, input="a", kernels_compiled=26, timings={"total": 1.0, "child_start": 30.0}),
            dict(base, input="b", timings={"total": 1.0}))
    t = BatchResult(recs, tmp_path, tmp_path / "r.jsonl", 32.0).totals()
    assert t["workers_compiled"] == 1 and t["compile_seconds"] == 30.0
    assert BatchResult(recs[1:], tmp_path, tmp_path / "r.jsonl", 1.0).totals()["workers_compiled"] == 0
    _print_summary(BatchResult(recs, tmp_path, tmp_path / "r.jsonl", 32.0))
    out = capsys.readouterr().out
    assert "kernels" in out and "compiled by 1 worker" in out and "30.0 s" in out
    _print_summary(BatchResult(recs[1:], tmp_path, tmp_path / "r.jsonl", 1.0))
    assert "kernels" not in capsys.readouterr().out


def test_warmup_side_by_side_shares_the_groups_and_loads_them_here(capsys):
    """Invariant: `meshfix warmup --processes 2` runs the longest group here and the other in a
    worker process; both report, in the order asked, and on this session's warm cache (the
    conftest warm-up compiled every group for tests/cli) nothing compiles, in either process."""
    from meshfix.cli import main
    from meshfix.kernels import GROUPS, _shares, count_compiles

    estimate = {g.name: g.estimate for g in GROUPS}
    names = ["exact", "grid", "tracer", "render"]
    shares = _shares(names, 2)
    assert sorted(sum(shares, [])) == sorted(names) and len(shares) == 2
    # the caller's share gets the longest group; greedy by estimate, the two differ by at most one group
    assert max(names, key=estimate.get) in shares[0]
    totals = [sum(estimate[n] for n in s) for s in shares]
    assert abs(totals[0] - totals[1]) <= max(estimate.values())
    with count_compiles() as here:
        code = main(["warmup", "-q", "--processes", "2", "render", "tracer"])
    out = capsys.readouterr().out.splitlines()
    assert code == 0 and here.count == 0
    assert [ln.split(":")[0] for ln in out] == ["render", "tracer"]
    assert all("loaded from the cache" in ln for ln in out), out


def test_warmup_refuses_no_processes(capsys):
    """Invariant: `meshfix warmup --processes 0` is one clear error line and exit 1, nothing compiled."""
    from meshfix.cli import main

    assert main(["warmup", "--processes", "0"]) != 0
    err = capsys.readouterr().err
    assert "--processes must be at least 1, got 0" in err and "Traceback" not in err

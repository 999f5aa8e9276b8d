"""Start-up of the command line: usage, a warm repair against pymeshfix, info, and a first run.

Each figure is the median of ``--repeats`` (default 5) fresh processes, with
a bare ``python -c pass`` timed in the same run for scale (the baseline).
Wall time and process time (user + system CPU of the child, from
``os.wait4``) are both recorded: on a shared machine the process time is the
steadier figure. The load average is recorded beside them. Each command runs once untimed
first (kernels and bytecode cached, as after an install: PYTHONDONTWRITEBYTECODE is unset for the
children, since pip compiles an installed package's bytecode).

* ``meshfix --help``, ``meshfix repair --help``;
* ``meshfix repair examples/torus_holes.obj -o out.ply`` with the kernels cached (warm),
  against pymeshfix's repair of the same file in a fresh process;
* ``meshfix info`` of ../shared/meshes/broken/stanford_bunny_res1_holes.obj, warm;
* with ``--fresh-venv``, once: a virtual environment under /tmp (the running
  environment's packages for the dependencies), ``pip install --no-deps`` of a copy of this checkout,
  and its first ``meshfix repair`` of the torus (kernels compiled then), then
  a second run.

Usage::

    python benchmarks/bench_startup.py [--repeats 5] [--fresh-venv]

Writes benchmarks/results/bench_startup.json and .md.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _results import stamp, stamp_line  # noqa: E402

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
TORUS = REPO / "examples" / "torus_holes.obj"
BUNNY = REPO.parent / "shared" / "meshes" / "broken" / "stanford_bunny_res1_holes.obj"
OUT = HERE / "results" / "bench_startup"

PYMESHFIX = (
    "import sys, numpy as np, trimesh, pymeshfix\n"
    "m = trimesh.load(sys.argv[1], force='mesh', process=False)\n"
    "V, F = pymeshfix.clean_from_arrays(np.asarray(m.vertices), np.asarray(m.faces))\n"
    "trimesh.Trimesh(V, F, process=False).export(sys.argv[2])\n"
)


def run_once(cmd: list[str], env=None, cwd=None) -> dict:
    """Wall and process seconds of one fresh process (it must exit 0)."""
    t = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env, cwd=cwd)
    _, status, ru = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t
    proc.returncode = os.waitstatus_to_exitcode(status)
    err = proc.stderr.read().decode(errors="replace")
    proc.stderr.close()
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited {proc.returncode}: {err[-2000:]}")
    return {"wall_s": wall, "cpu_s": ru.ru_utime + ru.ru_stime, "stderr": err}


def median_of(cmd: list[str], repeats: int, env=None, cwd=None) -> dict:
    runs = [run_once(cmd, env=env, cwd=cwd) for _ in range(repeats)]
    return {
        "wall_s": round(statistics.median(r["wall_s"] for r in runs), 3),
        "cpu_s": round(statistics.median(r["cpu_s"] for r in runs), 3),
        "runs": repeats,
    }


def fresh_venv(tmp: Path) -> dict:
    """Install this checkout into a new venv (dependencies from the running one) and time its first runs."""
    venv = tmp / "venv"
    t = time.perf_counter()
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", str(venv)], check=True)
    # the running environment's packages (numba, scipy, ...) are seen through a .pth file
    site = next((venv / "lib").glob("python*/site-packages"))
    import sysconfig

    (site / "_deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    src = tmp / "src"  # a copy: the build must leave no build/ or egg-info in the checkout
    shutil.copytree(REPO, src, ignore=shutil.ignore_patterns(".git", "__pycache__", "build", "*.egg-info"))
    subprocess.run([str(venv / "bin" / "pip"), "install", "-q", "--no-deps", str(src)], check=True,
                   env=dict(os.environ, PIP_NO_INPUT="1"))
    install = time.perf_counter() - t
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "NUMBA_CACHE_DIR")}
    out = tmp / "out.ply"
    cmd = [str(venv / "bin" / "meshfix"), "repair", str(TORUS), "-o", str(out)]
    first = run_once(cmd, env=env, cwd=tmp)
    second = run_once(cmd, env=env, cwd=tmp)
    # then every kernel of the exact group (what a large input's first exact repair compiles at
    # most): the estimate its first-run note gives
    warm_exact = run_once([str(venv / "bin" / "meshfix"), "warmup", "exact"], env=env, cwd=tmp)
    where = subprocess.run([str(venv / "bin" / "python"), "-c", "import meshfix; print(meshfix.__file__)"],
                           capture_output=True, text=True, env=env, cwd=tmp, check=True).stdout.strip()
    cached = sorted(p.name for p in Path(where).parent.rglob("*.nbi"))
    notes = [line for line in first["stderr"].splitlines() if "compiling" in line]
    return {
        "install_s": round(install, 1),
        "first_run": {"wall_s": round(first["wall_s"], 2), "cpu_s": round(first["cpu_s"], 2)},
        "second_run": {"wall_s": round(second["wall_s"], 2), "cpu_s": round(second["cpu_s"], 2)},
        "installed_at": where,
        "numba_index_files_in_site_packages": len(cached),
        "first_run_notes": notes,
        "warmup_exact_after": {"wall_s": round(warm_exact["wall_s"], 1), "cpu_s": round(warm_exact["cpu_s"], 1)},
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--fresh-venv", action="store_true", help="also time a first run in a new venv (a minute)")
    args = ap.parse_args()
    env = dict(os.environ, PYTHONPATH=str(REPO))
    # bytecode as an installed package has it (pip compiles it): with PYTHONDONTWRITEBYTECODE set
    # every fresh process would compile meshfix's sources again, a quarter of a second
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    meshfix = [sys.executable, "-m", "meshfix"]
    tmp = Path(tempfile.mkdtemp(prefix="bench_startup_"))
    n = args.repeats
    load_before = os.getloadavg()
    run_once(meshfix + ["repair", str(TORUS), "-o", str(tmp / "warm.ply")], env)  # compile if needed
    rows = {"python -c pass (baseline)": median_of([sys.executable, "-c", "pass"], n, env)}
    rows["meshfix --help"] = median_of(meshfix + ["--help"], n, env)
    rows["meshfix repair --help"] = median_of(meshfix + ["repair", "--help"], n, env)
    rows["meshfix repair torus_holes.obj (warm)"] = median_of(
        meshfix + ["repair", "-q", str(TORUS), "-o", str(tmp / "out.ply")], n, env)
    try:
        import pymeshfix  # noqa: F401

        run_once([sys.executable, "-c", PYMESHFIX, str(TORUS), str(tmp / "pmf.ply")], env)  # bytecode
        rows["pymeshfix torus_holes.obj"] = median_of(
            [sys.executable, "-c", PYMESHFIX, str(TORUS), str(tmp / "pmf.ply")], n, env)
    except ImportError:
        rows["pymeshfix torus_holes.obj"] = None
    if BUNNY.exists():
        run_once(meshfix + ["info", str(BUNNY)], env)
        rows["meshfix info stanford_bunny_res1_holes.obj (warm)"] = median_of(meshfix + ["info", str(BUNNY)], n, env)
    result = {
        "machine": {"python": platform.python_version(), "cpus": os.cpu_count(),
                    "load_average_before": [round(x, 2) for x in load_before],
                    "load_average_after": [round(x, 2) for x in os.getloadavg()]},
        "median_of": n,
        "rows": rows,
    }
    m, p = rows["meshfix repair torus_holes.obj (warm)"], rows["pymeshfix torus_holes.obj"]
    if p:
        result["repair_over_pymeshfix_cpu"] = round(m["cpu_s"] / p["cpu_s"], 2)
    if args.fresh_venv:
        result["fresh_venv"] = fresh_venv(tmp)
        result["machine"]["load_average_after_venv"] = [round(x, 2) for x in os.getloadavg()]
    shutil.rmtree(tmp, ignore_errors=True)
    result = stamp(result)
    OUT.parent.mkdir(exist_ok=True)
    OUT.with_suffix(".json").write_text(json.dumps(result, indent=2) + "\n")
    OUT.with_suffix(".md").write_text(markdown(result))
    print(markdown(result))


def markdown(result: dict) -> str:
    lines = [f"# bench_startup: median of {result['median_of']} fresh processes",
             "", stamp_line(result), "", f"Load average before / after: {result['machine']['load_average_before']} / "
             f"{result['machine']['load_average_after']} on {result['machine']['cpus']} CPUs "
             "(other work ran beside it: compare with the baseline row).", "",
             "| command | wall s | process s |", "|---|---:|---:|"]
    for name, r in result["rows"].items():
        lines.append(f"| {name} | " + ("- | - |" if r is None else f"{r['wall_s']:.3f} | {r['cpu_s']:.3f} |"))
    if "repair_over_pymeshfix_cpu" in result:
        lines += ["", f"Warm repair / pymeshfix, process time: {result['repair_over_pymeshfix_cpu']}"]
    fv = result.get("fresh_venv")
    if fv:
        lines += ["", f"Fresh venv (pip install of this checkout, {fv['install_s']} s): first repair "
                  f"{fv['first_run']['wall_s']} s wall / {fv['first_run']['cpu_s']} s process, second "
                  f"{fv['second_run']['wall_s']} s / {fv['second_run']['cpu_s']} s; numba cached "
                  f"{fv['numba_index_files_in_site_packages']} kernel index files in site-packages.",
                  "", "First-run notes: " + (" | ".join(fv["first_run_notes"]) or "none (nothing compiled)")]
        if "warmup_exact_after" in fv:
            w = fv["warmup_exact_after"]
            lines += ["", f"Then `meshfix warmup exact` (the rest of the exact group, which large inputs reach): "
                      f"{w['wall_s']} s wall / {w['cpu_s']} s process."]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()

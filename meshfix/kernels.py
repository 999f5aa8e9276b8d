"""The numba kernel groups, and :func:`warmup` (``meshfix.warmup()``), which compiles them ahead of time.

numba compiles a kernel at its first call and caches the machine code in the
package's ``__pycache__`` (``cache=True``), keyed by the source file. So the
first run after an install pays the compile, every later process loads it.
:func:`warmup` runs one small, generated workload per group, so that a
container image, a batch worker or a CI job can pay it up front
(``meshfix warmup``), and no timed repair or test has to.

The groups, in :data:`GROUPS`, are named by what uses them: ``exact`` (the
default ``auto`` -> exact repair: orientation, arrangement, fills,
certificate), ``grid`` (the sparse and dense grid methods, auto's fallback),
``tracer`` (Harnack tracing of the harmonic functions) and ``render`` (mesh
rendering). Each has an estimate of its whole compile, measured with an
empty cache (see ``benchmarks/results/bench_startup.md``), which the command
line prints, as an upper bound, the first time one of the group's kernels compiles.

The exact repair of a small input compiles none of its group: below about 10k faces (and for
loops up to 100 corners, Ω batches below 65k point-edge pairs) the same steps run in numpy,
with the same figures (issue 19: the bundled torus's first run after an install went from 36 s to
about 1.5 s). Larger inputs reach the compiled loops, which then compile once. Kernels are
made at their first call (:mod:`meshfix.jit`), so such a small repair does not import numba
or load a cached kernel either (setting numba's target up for the first one costs a third of a
second of a warm run).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class KernelGroup:
    """One set of kernels that compile together on a first run.

    Attributes
    ----------
    name : str
    what : str
        What uses them, for messages.
    modules : tuple of str
        Module prefixes of the group's kernels (a kernel belongs to the first
        group, in :data:`GROUPS` order, with a prefix of its module).
    estimate : float
        CPU seconds of compiling all of it, measured with an empty cache (benchmarks/bench_startup.py
        and ``meshfix warmup``; on a quiet machine that is also the wall time it adds): a first run
        that reaches only some of its kernels compiles less.
    """

    name: str
    what: str
    modules: tuple[str, ...]
    estimate: float


GROUPS = (
    KernelGroup("exact", "the exact repair (the default)",
                ("meshfix.winding", "meshfix.topology", "meshfix.geometry", "meshfix.extract.certify",
                 "meshfix.extract.crossing_filter", "meshfix.extract.crossing_kernels",
                 "meshfix.extract.intersections", "meshfix.extract.agreement", "meshfix.extract.exact"),
                28.0),
    KernelGroup("grid", "the grid methods (auto's fallback)", ("meshfix.extract", "meshfix.trace.steps"), 25.0),
    KernelGroup("tracer", "Harnack tracing of harmonic functions",
                ("meshfix.trace.functions", "meshfix.trace.hyperspherical", "meshfix.trace.riemann",
                 "meshfix.trace.harnack"), 20.0),
    KernelGroup("render", "mesh rendering", ("meshfix.trace",), 10.0),
)
"""Every kernel group, in the order :func:`warmup` compiles them."""

GROUP_NAMES = tuple(g.name for g in GROUPS)
_ESTIMATES = {g.name: g.estimate for g in GROUPS}


def kernel_group(module: str) -> KernelGroup | None:
    """The group of a kernel defined in ``module`` (None for a module outside meshfix's groups).

    Example
    -------
    >>> kernel_group("meshfix.winding.orient").name
    'exact'
    >>> kernel_group("meshfix.extract.sparse").name
    'grid'
    """
    for g in GROUPS:
        if any(module == p or module.startswith(p + ".") for p in g.modules):
            return g
    return None


def _exact() -> None:
    from meshfix import synthetic
    from meshfix.pipeline import repair

    V, F = synthetic.icosphere(2)
    V, F = synthetic.flip_patch(*synthetic.with_holes(V, F, rng=np.random.default_rng(0)), [0, 0, 1], 0.5)
    repair(V, F, method="exact")
    repair(*synthetic.overlapping_spheres(subdivisions=1), method="exact")  # crossings: the arrangement
    repair(*synthetic.overlapping_spheres(subdivisions=1), method="exact", fill="sheet")
    # small inputs take numpy paths; a larger one, and a large batch of Ω and ∇Ω, reach the kernels
    repair(*synthetic.with_holes(*synthetic.icosphere(5), rng=np.random.default_rng(0)), method="exact")
    from meshfix.extract.crossing_filter import undecided_faces
    from meshfix.winding import singular_edges
    from meshfix.winding.angle_valued import NUMPY_MAX_WORK, PARALLEL_MIN_WORK, boundary

    undecided_faces(*synthetic.icosphere(2), compiled=True)  # the pair loop of large inputs
    big = (np.array([[-2.0, -2.0, 0.0], [2.0, -2.0, 0.1], [0.0, 2.0, -0.1]]), np.array([[0, 1, 2]]))
    undecided_faces(*synthetic.concatenate(synthetic.icosphere(2), big), compiled=True)  # and its big faces
    from meshfix.winding.direct import direct_winding_number

    for k in (32, 256):  # the exact w of a few points, compiled: one thread, then the parallel kernel
        direct_winding_number(*synthetic.icosphere(4), np.zeros((k, 3)))
    b = boundary(V, *singular_edges(F))
    rng = np.random.default_rng(0)
    for work in (NUMPY_MAX_WORK, PARALLEL_MIN_WORK):  # the serial kernels, then the parallel ones
        Q = rng.normal(size=(work // max(b.n_edges, 1) + 1, 3))
        b.solid_angle(Q)
        b.gradient(Q)
    # the winding agreement's ray crossings (its path where many faces differ from the input's)
    from meshfix.winding.ray_count import ray_winding

    ray_winding(*synthetic.icosphere(2), rng.normal(size=(64, 3)), compiled=True)
    # the certificates' ball bounds: all edges, and the clusters' near and far field
    from meshfix.winding.edge_tree import near_far_bounds

    b.ball_bounds(Q, 0.01)
    b.area_bound(Q, 0.01)
    near_far_bounds(b.clusters, Q, 0.01)


def _grid() -> None:
    from meshfix import synthetic
    from meshfix.pipeline import repair

    V, F = synthetic.with_holes(*synthetic.icosphere(1), rng=np.random.default_rng(0))
    repair(V, F, method="harnack", resolution=16)
    repair(V, F, method="mc", resolution=16)
    repair(*synthetic.overlapping_spheres(subdivisions=1), method="harnack", resolution=16)
    # grid edges that cross the fill sheet of wide holes: the crossings' fill brackets
    V, F = synthetic.remove_faces(*synthetic.icosphere(2), [[1, 0, 0], [0, 0, 1]], 0.3)
    repair(V, F, method="harnack", resolution=16)


def _tracer() -> None:
    from meshfix.trace import (
        DipoleSum,
        Gyroid,
        HypersphericalHarmonic,
        SphericalHarmonic,
        orbit_camera,
        polygon_solid_angle,
        render_function,
        riemann_surface,
    )

    t = np.linspace(0.0, 2 * np.pi, 17)[:-1]
    loop = np.stack([np.cos(t), np.sin(t), 0.2 * np.sin(3 * t)], axis=1)
    rng = np.random.default_rng(0)
    P = rng.normal(size=(20, 3))
    P /= np.linalg.norm(P, axis=1, keepdims=True)
    for fn in (SphericalHarmonic(3, 2), HypersphericalHarmonic(4, 2, 0), Gyroid(),
               polygon_solid_angle([loop]), DipoleSum(P, P), riemann_surface("log")):
        camera = orbit_camera(fn.bounds, size=(8, 6))
        render_function(fn, camera, max_steps=200)


def _render() -> None:
    from meshfix import synthetic
    from meshfix.trace import orbit_camera, render_mesh
    from meshfix.winding.orient import orient

    V, F = synthetic.with_holes(*synthetic.icosphere(1), rng=np.random.default_rng(0))
    F = orient(V, F).F
    camera = orbit_camera(np.stack([V.min(axis=0), V.max(axis=0)]), size=(8, 6))
    render_mesh(V, F, camera, max_steps=200)


_WORKLOADS: dict[str, Callable[[], None]] = {"exact": _exact, "grid": _grid, "tracer": _tracer,
                                             "render": _render}


def warmup(groups: Iterable[str] | None = None, *, progress=None, processes: int = 1) -> dict[str, dict]:
    """Compile, or load from the on-disk cache, the kernels of ``groups`` (default: all).

    Parameters
    ----------
    groups : iterable of str or None
        Names from :data:`GROUP_NAMES`; None for all, in that order.
    progress : callable or None
        ``progress(stage, done, total)``, called with ``stage="warmup"`` before
        the first group and as each one finishes (done counts finished groups).
    processes : int
        How many processes compile side by side (at most one per group). With
        more than 1 the groups are shared out by their estimates, longest first;
        this process runs its share while fresh worker processes run the others
        into numba's on-disk cache (written per kernel, so processes compiling
        different groups do not conflict; a kernel two groups share is loaded by
        the later one when the earlier has cached it), then loads theirs. So a first
        run on a machine with several cores takes about the longest share instead
        of the sum; on a warm cache it only adds a worker's start-up, beside this
        process's own loads.

    Returns
    -------
    dict
        Per group, in the order of ``groups``: ``seconds`` (wall time of its
        workload, in the process that ran it), ``compiled`` (kernels numba
        compiled, 0 when everything came from the cache; side by side, a kernel
        that two groups share may count in both).

    Example
    -------
    >>> warmup(["exact"])["exact"]["compiled"]  # doctest: +SKIP
    0
    """
    from meshfix.errors import OptionError

    names = list(GROUP_NAMES if groups is None else groups)
    bad = [n for n in names if n not in _WORKLOADS]
    if bad:
        raise OptionError("groups", f"must be among {', '.join(GROUP_NAMES)}, got {', '.join(bad)}")
    if isinstance(processes, bool) or not isinstance(processes, int) or processes < 1:
        raise OptionError("processes", f"must be a positive integer, got {processes!r}")
    shares = _shares(names, min(processes, len(names)))
    report = (lambda done: progress("warmup", done, len(names))) if progress is not None else (lambda done: None)
    report(0)
    out: dict[str, dict] = {}
    if len(shares) == 1:
        for name in shares[0]:
            out[name] = _warmup_group(name)
            report(len(out))
        return {name: out[name] for name in names}
    # spawn, not fork: a fork must not inherit the threads of the parallel kernels this process ran
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    with ProcessPoolExecutor(len(shares) - 1, mp_context=multiprocessing.get_context("spawn")) as pool:
        # the workers take the other groups longest first (with one worker: its share, in order)
        rest = sorted((n for share in shares[1:] for n in share), key=lambda n: -_ESTIMATES[n])
        futures = {pool.submit(_warmup_group, name): name for name in rest}
        for name in shares[0]:
            out[name] = _warmup_group(name)
            report(len(out))
        pending = set(futures)
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in sorted(finished, key=lambda f: rest.index(futures[f])):
                out[futures[future]] = future.result()
                report(len(out))
    for name in rest:  # load what the workers compiled (a kernel numba could not cache compiles here)
        out[name]["compiled"] += _warmup_group(name)["compiled"]
    return {name: out[name] for name in names}


def _shares(names: list[str], k: int) -> list[list[str]]:
    """``names`` in ``k`` shares of about equal estimated compile time: longest first, each to the
    share with the least so far (the first share, the caller's, gets the longest group)."""
    shares: list[list[str]] = [[] for _ in range(k)]
    load = [0.0] * k
    for name in sorted(names, key=lambda n: -_ESTIMATES[n]):
        i = load.index(min(load))
        shares[i].append(name)
        load[i] += _ESTIMATES[name]
    return shares


def _warmup_group(name: str) -> dict:
    """Run one group's workload in this process: its wall time and the kernels it compiled."""
    with count_compiles() as compiled:
        t = time.perf_counter()
        _WORKLOADS[name]()
    return {"seconds": time.perf_counter() - t, "compiled": compiled.count}


class count_compiles:
    """A context manager that counts numba's real compiles of meshfix kernels (cache loads are not
    compiles) while it is open; ``.count`` after it closes, ``.groups`` the groups that compiled.

    Example
    -------
    >>> with count_compiles() as c:  # doctest: +SKIP
    ...     repair(V, F)
    >>> c.count  # doctest: +SKIP
    0
    """

    def __init__(self):
        self.count = 0
        self.groups: set[str] = set()
        self._cm = None

    def __enter__(self):
        from numba.core import event

        counter = self

        class _Listener(event.Listener):
            def on_start(self, ev):
                group = kernel_group(_module_of(ev))
                if group is not None:
                    counter.count += 1
                    counter.groups.add(group.name)

            def on_end(self, ev):
                pass

        self._cm = event.install_listener("numba:compile", _Listener())
        self._cm.__enter__()
        return self

    def __exit__(self, *exc):
        return self._cm.__exit__(*exc)


def _module_of(ev) -> str:
    """The module of the Python function a numba compile event is for ('' when unknown)."""
    dispatcher = (ev.data or {}).get("dispatcher")
    fn = getattr(dispatcher, "py_func", None)
    return getattr(fn, "__module__", "") or ""

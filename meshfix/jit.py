"""numba kernels made at their first call: importing a module of kernels does not import numba.

``@njit(...)`` is ``numba.njit(...)`` deferred: the decorated function becomes a
:class:`LazyKernel`, and numba is imported, and the kernel compiled or loaded from
its on-disk cache (``cache=True``: the same cache as with ``numba.njit``, keyed by
the source file), only when it is first called. A small repair that runs the numpy
paths only then never imports numba, a quarter of a second of a warm run (issue 19).

A kernel that calls another one, or inlines it (``inline="always"``), sees the real
dispatcher: a :class:`LazyKernel` gives numba its type (``_numba_type_``) and its
attributes. ``prange`` is ``range`` until numba is loaded, then ``numba.prange`` in
every module that took it from here (kernels find it among their globals when they
compile).

Example
-------
>>> from meshfix.jit import njit
>>> @njit(cache=False)
... def twice(x):
...     return 2 * x
>>> twice(21)
42
"""

from __future__ import annotations

import sys
import threading

_modules: list[dict] = []
"""The globals of every module with a lazy kernel, where numba's objects replace the stand-ins."""
_lock = threading.RLock()
_hooks: list = []
"""Callables to run once numba is loaded (:func:`call_when_loaded`)."""
_kernel_functions: set = set()
"""The Python functions of every lazy kernel (to tell a kernel's callees among its globals)."""


def prange(*args):
    """``range`` until numba is loaded (a kernel then compiles with ``numba.prange``)."""
    return range(*args)


def njit(*args, **options):
    """``numba.njit`` at the first call; as a decorator, with options or without."""
    if args and callable(args[0]) and not options:
        return LazyKernel(args[0], {})
    if args:
        raise TypeError("njit takes keyword options only (no signatures)")
    return lambda fn: LazyKernel(fn, options)


class LazyKernel:
    """A numba kernel that is made (compiled or loaded from the cache) at its first use.

    Calling it calls the dispatcher; any attribute (``py_func``, ``signatures``, ...) is the
    dispatcher's.
    """

    def __init__(self, fn, options: dict):
        self.__wrapped__ = fn
        self.__name__ = fn.__name__
        self.__qualname__ = fn.__qualname__
        self.__module__ = fn.__module__
        self.__doc__ = fn.__doc__
        self._options = options
        self._dispatcher = None
        _kernel_functions.add(fn)
        with _lock:
            if not any(g is fn.__globals__ for g in _modules):
                _modules.append(fn.__globals__)

    @property
    def dispatcher(self):
        """The numba dispatcher (made now if it was not yet)."""
        if self._dispatcher is None:
            with _lock:
                if self._dispatcher is None:
                    import numba

                    _run_hooks()
                    _bind({prange: numba.prange})
                    self._dispatcher = numba.njit(**self._options)(self.__wrapped__)
                    if self._options.get("cache"):
                        _stamp_callees(self._dispatcher, self.__wrapped__)
                    _bind({self: self._dispatcher})
        return self._dispatcher

    @property
    def _numba_type_(self):  # how numba types this object where a kernel calls it
        return self.dispatcher._numba_type_

    def __call__(self, *args, **kwargs):
        return self.dispatcher(*args, **kwargs)

    def __getattr__(self, name):  # only for names not set in __init__
        if name.startswith("__") or name in ("_options", "_dispatcher"):
            raise AttributeError(name)
        return getattr(self.dispatcher, name)

    def __repr__(self):
        state = "made" if self._dispatcher is not None else "not made yet"
        return f"<LazyKernel {self.__module__}.{self.__qualname__} ({state})>"


def _stamp_callees(dispatcher, fn) -> None:
    """Make the on-disk cache of ``fn``'s kernel stale when a kernel it calls or inlines changes.

    numba keys a cached kernel by the hash of its own source file only, yet the machine code it
    caches holds its callees compiled in (inlined or linked): after a callee in another file
    changes, the caller would load the old callee's code (measured: a kernel inlining ``x + 1``
    from another module still returned ``x + 1`` after that became ``x + 2``). So the stamp the
    cache index is written with, and compared against, also holds the hash of every file defining
    a lazy kernel, or a meshfix numba kernel, that ``fn`` reaches through its globals (module
    attributes included), transitively. Callees passed as arguments are typed by numba from the call instead, and are not
    covered. Where numba's cache object has another layout (a future numba), nothing changes.
    """
    cache_file = getattr(getattr(dispatcher, "_cache", None), "_cache_file", None)
    if cache_file is None or not hasattr(cache_file, "_source_stamp"):
        return
    try:
        files = sorted(_callee_files(fn, {fn}) - {_source_file(fn)})
        hashes = tuple(_file_hash(f) for f in files)
    except (OSError, TypeError):  # a callee with no readable source file (zipped, built in): numba's stamp
        return
    if files:
        cache_file._source_stamp = (cache_file._source_stamp, hashes)


def stamp_callees(namespace: dict) -> None:
    """:func:`_stamp_callees` for the ``numba.njit(cache=True)`` kernels of a module that uses numba
    directly (called at its end with ``globals()``): their caches go stale with their callees too."""
    for value in list(namespace.values()):
        fn = getattr(value, "py_func", None)
        if fn is not None and getattr(fn, "__module__", None) == namespace.get("__name__"):
            _stamp_callees(value, fn)


def _callee_files(fn, seen: set) -> set:
    """Source files of the lazy kernels ``fn`` reaches through its globals, transitively, and its own."""
    import types

    out = {_source_file(fn)}
    names = set()
    stack = [fn.__code__]
    while stack:  # nested code objects too (comprehensions, closures)
        code = stack.pop()
        names.update(code.co_names)
        stack.extend(c for c in code.co_consts if isinstance(c, types.CodeType))
    values = [fn.__globals__.get(n) for n in names]
    values += [getattr(m, n, None) for m in values if isinstance(m, types.ModuleType) for n in names]
    for v in values:
        callee = getattr(v, "__wrapped__", None) if isinstance(v, LazyKernel) else getattr(v, "py_func", None)
        ours = callee in _kernel_functions or getattr(callee, "__module__", "").startswith("meshfix.")
        if ours and callee not in seen:
            seen.add(callee)
            out |= _callee_files(callee, seen)
    return out


def _source_file(fn) -> str:
    import inspect

    return inspect.getfile(fn)


def _file_hash(path: str) -> str:
    import hashlib
    import os

    st = os.stat(path)
    key = (path, st.st_mtime_ns, st.st_size)
    if key not in _hashes:
        with open(path, "rb") as f:
            _hashes[key] = hashlib.sha256(f.read()).hexdigest()
    return _hashes[key]


_hashes: dict = {}


def made(kernel) -> bool:
    """Whether ``kernel`` (a :class:`LazyKernel`, or the dispatcher it became) is compiled or loaded in
    this process for at least one signature: calling it again then costs no set-up.

    Example
    -------
    >>> @njit(cache=False)
    ... def one():
    ...     return 1
    >>> made(one), one(), made(one)
    (False, 1, True)
    """
    if isinstance(kernel, LazyKernel):
        if kernel._dispatcher is None:
            return False
        kernel = kernel._dispatcher
    return len(getattr(kernel, "signatures", ())) > 0


def _bind(replace: dict) -> None:
    """In every module with a lazy kernel, the globals that are a key of ``replace`` become its value
    (the dispatcher for its stand-in, ``numba.prange`` for :func:`prange`)."""
    by_id = {id(k): v for k, v in replace.items()}
    for g in _modules:
        for name, value in list(g.items()):
            new = by_id.get(id(value))
            if new is not None:
                g[name] = new


def call_when_loaded(hook):
    """Call ``hook()`` once numba is loaded: now if it is, else just before the first lazy kernel is
    made (numba's event listeners, for instance, can be installed then without importing numba
    earlier). Returns a function that cancels a call not yet made."""
    with _lock:
        if "numba" not in sys.modules:
            _hooks.append(hook)
            return lambda: _cancel(hook)
    hook()
    return lambda: None


def _cancel(hook) -> None:
    with _lock:
        if hook in _hooks:
            _hooks.remove(hook)


def _run_hooks() -> None:
    while _hooks:
        _hooks.pop(0)()

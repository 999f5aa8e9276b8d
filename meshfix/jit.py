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

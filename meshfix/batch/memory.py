"""The memory limit of a batch child: what it needs to start, and which failures mean the limit was hit.

A child caps its own address space (``RLIMIT_AS``) once its start-up is done
(:func:`limit_memory`); if it already uses more, the limit is too low for it
to start and it runs nothing. Under the limit, an allocation that fails shows
up as a ``MemoryError``, or, when code cannot be mapped, as an ``OSError`` or
``ImportError`` from the loader (:func:`out_of_memory`); both are ``memory``
failures of the file, never ``repair`` ones.
"""

from __future__ import annotations

import errno
import resource

_MEMORY_SIGNS = ("cannot allocate memory", "failed to map segment", "shared object", "out of memory")
"""Words of an OSError or ImportError that, under a memory limit, mean that code or data could
not be mapped: glibc's ``dlopen`` and llvmlite report an exhausted address space this way."""


def limit_memory(max_memory: int | None) -> dict | None:
    """Lower this process's ``RLIMIT_AS`` to ``max_memory`` bytes, unless it already uses that much.

    Returns None when the limit is set (or there is none), otherwise the
    failure outcome: the limit is too low for the child to start.
    """
    if max_memory is None:
        return None
    need = address_space()
    if need is not None and need >= max_memory:
        return {"status": "failed", "error_kind": "memory", "error": too_low_to_start(need, max_memory)}
    _soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    limit = int(max_memory) if hard == resource.RLIM_INFINITY else min(int(max_memory), hard)
    resource.setrlimit(resource.RLIMIT_AS, (limit, hard))
    return None


def too_low_to_start(need: int, max_memory: int) -> str:
    """The message of a child that cannot start under the limit."""
    return (f"--max-memory {max_memory / 2**30:.3g} GiB is too low for a batch child to start: "
            f"its interpreter and libraries already take {need / 2**30:.2f} GiB of address space; "
            "raise --max-memory")


def address_space() -> int | None:
    """This process's current address space in bytes (``VmSize``), or None where /proc is missing."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmSize:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def out_of_memory(exc: BaseException) -> bool:
    """Whether ``exc`` means the memory limit was hit: a MemoryError, or under a limit an
    OSError or ImportError that says code or memory could not be mapped (``_MEMORY_SIGNS``)."""
    if isinstance(exc, MemoryError):
        return True
    if not isinstance(exc, (OSError, ImportError)):
        return False
    if resource.getrlimit(resource.RLIMIT_AS)[0] == resource.RLIM_INFINITY:
        return False
    if getattr(exc, "errno", None) == errno.ENOMEM:
        return True
    text = str(exc).lower()
    return any(sign in text for sign in _MEMORY_SIGNS)


def memory_message(exc: BaseException, max_memory: int | None) -> str:
    """The error of a job that ran out of memory: the limit, and the library that failed to load, if one did."""
    limit = f": --max-memory {max_memory / 2**30:.3g} GiB is too low to run this file" if max_memory else ""
    detail = str(exc).strip()
    if isinstance(exc, MemoryError) and detail and not detail.startswith(("OSError", "ImportError")):
        detail = ""  # numpy's "Unable to allocate ..." adds little; a library that failed to load does
    return f"out of memory{limit}" + (f" ({detail})" if detail else "")

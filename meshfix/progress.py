"""The progress callback every long stage reports to: ``progress(stage, done, total)``."""

from __future__ import annotations


def tick(progress, stage: str, done: float, total: float = 1.0) -> None:
    """Call ``progress(stage, done, total)`` unless ``progress`` is None.

    Example
    -------
    >>> tick(lambda *a: print(*a), "certify", 0)
    certify 0 1.0
    """
    if progress is not None:
        progress(stage, done, total)

"""The render's budget: refuse, before any ray is traced, an image that would not fit or not end.

Memory grows with the pixels: the rays, their hits and the image take about
:data:`RENDER_BYTES_PER_PIXEL` each (peak RSS growth from 300x200 to 1200x900,
measured for ``sph:2,0`` at about 320 bytes and for a mesh at about 130, so the
estimate errs high). Time grows with the steps a ray may take: a ray that never
converges takes ``max_steps`` of them, so ``max_steps`` is bounded too.
"""

from __future__ import annotations

from meshfix.defaults import RENDER_MAX_BYTES, RENDER_STEPS_LIMIT  # noqa: F401 - defined there for the CLI
from meshfix.errors import OptionError

RENDER_BYTES_PER_PIXEL = 400


def render_bytes(width: int, height: int) -> int:
    """Estimated peak memory of a ``width`` x ``height`` render, in bytes.

    Example
    -------
    >>> render_bytes(800, 600) / 2**20 < 200
    True
    """
    return int(width) * int(height) * RENDER_BYTES_PER_PIXEL


def check_render_budget(width: int, height: int, max_steps: int) -> None:
    """Raise :class:`~meshfix.errors.OptionError` when a render would exceed its memory budget or
    its rays could step without end in practice.

    Example
    -------
    >>> check_render_budget(16384, 16384, 2000)
    Traceback (most recent call last):
    ...
    meshfix.errors.OptionError: size 16384x16384 needs about 100 GiB to render (limit 8 GiB, about 400 bytes a pixel); render at most about 21 million pixels, e.g. 5350x4013
    """
    if not 1 <= max_steps <= RENDER_STEPS_LIMIT:
        raise OptionError("max_steps", f"must be between 1 and {RENDER_STEPS_LIMIT}, got {max_steps}")
    need = render_bytes(width, height)
    if need > RENDER_MAX_BYTES:
        pixels = RENDER_MAX_BYTES // RENDER_BYTES_PER_PIXEL
        w = int((pixels * 4 / 3) ** 0.5)
        raise OptionError(
            "size", f"{width}x{height} needs about {need / 2**30:.0f} GiB to render (limit "
            f"{RENDER_MAX_BYTES / 2**30:.0f} GiB, about {RENDER_BYTES_PER_PIXEL} bytes a pixel); render at most "
            f"about {pixels / 1e6:.0f} million pixels, e.g. {w}x{pixels // w}")

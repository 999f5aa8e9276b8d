"""Reading point files: query points (x y z), and oriented points for dipole sums."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from meshfix._validate import as_points
from meshfix.errors import MeshError
from meshfix.io import READ_FORMATS, check_regular_file, read_mesh

POINT_FORMATS = ("npy", "csv", "txt")


def read_points(path) -> np.ndarray:
    """Query points from a .npy (k, 3) array, or a .csv / whitespace .txt table of x y z rows.

    Returns
    -------
    Q : (k, 3) float64, k >= 1

    Raises
    ------
    MeshError
        For a missing, unreadable or corrupt file, an unknown extension, a wrong
        shape, NaN/inf values, or no points.

    Example
    -------
    >>> Q = read_points("points.csv")  # doctest: +SKIP
    """
    p = Path(path)
    fmt = p.suffix.lower().lstrip(".")
    check_regular_file(p, "points file")
    if fmt not in POINT_FORMATS:
        raise MeshError(f"{p}: unknown points format '.{fmt}' (readable: {', '.join(POINT_FORMATS)})")
    try:
        if fmt == "npy":
            Q = np.load(p, allow_pickle=False)
        else:
            Q = _read_table(p, "," if fmt == "csv" else None)
    except (ValueError, EOFError) as exc:
        raise MeshError(f"{p}: corrupt {fmt} points file ({_first_line(exc)})") from None
    except PermissionError:
        raise MeshError(f"{p}: cannot read: permission denied") from None
    Q = as_points(Q, name=f"{p}: points")
    if len(Q) == 0:
        raise MeshError(f"{p}: no points")
    return Q


def _read_table(p: Path, delimiter: str | None) -> np.ndarray:
    with open(p, encoding="utf-8", errors="replace") as fh:
        lines = [ln for ln in fh if ln.strip() and not ln.lstrip().startswith("#")]
    if lines and not _numeric(lines[0], delimiter):
        lines = lines[1:]  # a header row such as "x,y,z"
    if not lines:
        return np.zeros((0, 3))
    return np.loadtxt(lines, delimiter=delimiter, ndmin=2, dtype=np.float64)


def _numeric(line: str, delimiter: str | None) -> bool:
    try:
        [float(t) for t in line.split(delimiter)]
    except ValueError:
        return False
    return True


def _first_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())[:200]


def read_oriented_points(path) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Oriented points with areas, for a dipole sum (Barill et al. 2018).

    A mesh file gives its face centroids, area-weighted normals and areas; a
    .npy or whitespace .txt table gives rows ``x y z nx ny nz [area]``.

    Returns
    -------
    P : (k, 3) float64
    N : (k, 3) float64
    A : (k,) float64 or None
        None when the table has no area column.
    """
    p = Path(path)
    if check_regular_file(p, "file of oriented points").st_size == 0:
        raise MeshError(f"{p}: empty file (no oriented points)")
    if p.suffix.lower().lstrip(".") in READ_FORMATS:
        m = read_mesh(p)
        T = m.V[m.F]  # (f, 3, 3)
        N = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
        A = 0.5 * np.linalg.norm(N, axis=1)
        keep = A > 0
        return T[keep].mean(axis=1), N[keep], A[keep]
    try:
        X = np.load(p, allow_pickle=False) if p.suffix.lower() == ".npy" else np.loadtxt(p, ndmin=2)
    except (ValueError, OSError, EOFError) as exc:
        raise MeshError(f"{p}: cannot read oriented points: {_first_line(exc)}") from None
    X = np.asarray(X, dtype=np.float64)
    if X.ndim != 2 or X.shape[1] not in (6, 7):
        raise MeshError(
            f"{p}: oriented points need 6 or 7 columns (x y z nx ny nz [area]), got {X.shape}"
        )
    if not np.isfinite(X).all():
        raise MeshError(f"{p}: oriented points have NaN or inf values")
    return X[:, :3], X[:, 3:6], (X[:, 6] if X.shape[1] == 7 else None)

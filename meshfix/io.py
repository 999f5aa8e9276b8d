"""Reading and writing meshes: every format through one door, writes atomic.

OBJ and OFF are parsed here so that UV or normal seams never split vertices
and polygons are fan-triangulated in file order. PLY, STL, GLB/glTF and 3MF go
through trimesh with ``process=False``; scenes are flattened with their node
transforms. Vertices with bit-identical coordinates are then welded (STL files
are soups until welded).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

from meshfix.errors import MeshError
from meshfix.mesh import Mesh

READ_FORMATS = ("obj", "off", "ply", "stl", "glb", "gltf", "3mf")
WRITE_FORMATS = ("obj", "off", "ply", "stl", "glb")
DEFAULT_MAX_FACES = 20_000_000
"""Inputs with more triangles than this are refused before they fill memory."""


def read_mesh(path, *, weld: bool = True, max_faces: int | None = DEFAULT_MAX_FACES) -> Mesh:
    """Read a triangle mesh from a file.

    Parameters
    ----------
    path : str or Path
        An OBJ, OFF, PLY, STL (ASCII or binary), GLB/glTF or 3MF file.
    weld : bool
        Merge vertices whose coordinates are bit-identical. The count is
        recorded in ``Mesh.welded_vertices``.
    max_faces : int or None
        Refuse inputs with more triangles than this (None: no limit).

    Returns
    -------
    Mesh

    Raises
    ------
    MeshError
        For a missing path, a directory, an unreadable, corrupt or empty file,
        an unknown extension, NaN/inf coordinates, bad indices, or too many faces.

    Example
    -------
    >>> mesh = read_mesh("examples/torus_holes.obj")  # doctest: +SKIP
    >>> mesh.F.shape  # doctest: +SKIP
    (1150, 3)
    """
    p = Path(path)
    if not p.exists():
        raise MeshError(f"{p}: no such file")
    if p.is_dir():
        raise MeshError(f"{p}: is a directory, not a mesh file")
    fmt = p.suffix.lower().lstrip(".")
    if fmt not in READ_FORMATS:
        raise MeshError(
            f"{p}: unknown mesh format '.{fmt}' (readable: {', '.join(READ_FORMATS)})"
        )
    if max_faces is not None:
        _check_size(p, fmt, max_faces)
    try:
        if fmt == "obj":
            V, polys = _read_obj(p)
        elif fmt == "off":
            V, polys = _read_off(p)
        else:
            V, polys = _read_trimesh(p, fmt)
    except MeshError:
        raise
    except (OSError, UnicodeDecodeError) as exc:
        raise MeshError(f"{p}: cannot read: {exc}") from None
    except Exception as exc:  # noqa: BLE001 - a corrupt file can make a parser raise anything
        raise MeshError(f"{p}: corrupt or unsupported {fmt.upper()} file ({type(exc).__name__}: {exc})") from None

    F, n_polygons = _triangulate(polys, p)
    if len(F) == 0 or len(V) == 0:
        raise MeshError(f"{p}: empty mesh (no faces)")
    if max_faces is not None and len(F) > max_faces:
        raise MeshError(f"{p}: {len(F)} faces is more than the limit of {max_faces} (see --max-faces)")
    V = np.asarray(V, dtype=np.float64)
    if not np.isfinite(V).all():
        bad = int((~np.isfinite(V)).any(axis=1).sum())
        raise MeshError(f"{p}: {bad} vertices have NaN or inf coordinates")
    if F.min() < 0 or F.max() >= len(V):
        raise MeshError(
            f"{p}: face indices out of range [0, {len(V)}): min {F.min()}, max {F.max()}"
        )
    welded = 0
    if weld:
        V, F, welded = weld_vertices(V, F)
    return Mesh(
        V=V,
        F=F,
        name=p.stem,
        source_format=fmt,
        path=str(p.resolve()),
        welded_vertices=welded,
        polygons_triangulated=n_polygons,
    )


def weld_vertices(V: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """Merge vertices with bit-identical coordinates.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64

    Returns
    -------
    V : (n', 3) float64
        Unique vertices in order of first use.
    F : (m, 3) int64
        Faces re-indexed into the new ``V``.
    welded : int
        ``n - n'``.
    """
    V = np.ascontiguousarray(V, dtype=np.float64) + 0.0  # folds -0.0 into 0.0
    keys = V.view(np.dtype((np.void, V.dtype.itemsize * 3))).ravel()
    _, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
    order = np.argsort(first)  # keep vertices in the order they first appear
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    V_new = V[first[order]]
    F_new = rank[inverse.ravel()][F]
    return V_new, F_new.astype(np.int64), len(V) - len(V_new)


def write_mesh(path, mesh: Mesh | tuple) -> Path:
    """Write a mesh atomically; the format comes from the extension.

    The data go to a temporary file in the same folder, which is then renamed
    over ``path``, so a reader never sees a half-written file.

    Parameters
    ----------
    path : str or Path
        Destination ending in .obj, .off, .ply, .stl or .glb.
    mesh : Mesh or (V, F)

    Raises
    ------
    MeshError
        For an unknown extension, or when ``path`` is the file ``mesh`` was read from.
    """
    if not isinstance(mesh, Mesh):
        V, F = mesh
        mesh = Mesh(V=V, F=F)
    p = Path(path)
    fmt = p.suffix.lower().lstrip(".")
    if fmt not in WRITE_FORMATS:
        raise MeshError(
            f"{p}: cannot write format '.{fmt}' (writable: {', '.join(WRITE_FORMATS)})"
        )
    if mesh.path is not None and p.exists() and p.resolve() == Path(mesh.path):
        raise MeshError(f"{p}: refusing to overwrite the input file")
    if not p.parent.exists():
        raise MeshError(f"{p.parent}: output folder does not exist")
    if fmt == "off":
        data = _off_bytes(mesh.V, mesh.F)
    elif fmt == "obj":
        data = _obj_bytes(mesh.V, mesh.F)
    else:
        import trimesh

        tm = trimesh.Trimesh(vertices=mesh.V, faces=mesh.F, process=False)
        data = tm.export(file_type=fmt)
        if isinstance(data, str):
            data = data.encode()
    atomic_write_bytes(p, data)
    return p


def atomic_write_bytes(path, data: bytes) -> None:
    """Write ``data`` to a temporary file beside ``path``, then rename it over ``path``."""
    p = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, p)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


# --- readers ----------------------------------------------------------------


def _check_size(p: Path, fmt: str, max_faces: int) -> None:
    """Refuse files that are plainly too large before parsing them."""
    size = p.stat().st_size
    if size == 0:
        raise MeshError(f"{p}: empty file")
    if fmt == "stl":
        with open(p, "rb") as fh:
            head = fh.read(84)
        if len(head) == 84 and not head[:5].lower().startswith(b"solid"):
            n = int(np.frombuffer(head[80:84], dtype="<u4")[0])
            if n > max_faces:
                raise MeshError(
                    f"{p}: {n} faces is more than the limit of {max_faces} (see --max-faces)"
                )
    # The smallest text triangle takes about 20 bytes; a file that must hold
    # more triangles than the limit is refused before it is parsed.
    if size > 50 * 20 * max_faces:
        raise MeshError(f"{p}: {size / 2**30:.1f} GiB is too large for --max-faces {max_faces}")


def _parse_index(token: str, n: int) -> int:
    i = int(token.split("/", 1)[0])
    # OBJ indices are 1-based; negative ones count back from the last vertex.
    return i - 1 if i > 0 else n + i if i < 0 else -(10**12)


def _read_obj(p: Path) -> tuple[np.ndarray, list[list[int]]]:
    verts: list[list[float]] = []
    polys: list[list[int]] = []
    with open(p, encoding="utf-8", errors="replace") as fh:
        for lineno, line in enumerate(fh, 1):
            if line.startswith("v "):
                parts = line.split()
                if len(parts) < 4:
                    raise MeshError(f"{p}:{lineno}: vertex needs 3 coordinates")
                try:
                    verts.append([float(parts[1]), float(parts[2]), float(parts[3])])
                except ValueError:
                    raise MeshError(f"{p}:{lineno}: bad vertex coordinates") from None
            elif line.startswith("f "):
                try:
                    polys.append([_parse_index(t, len(verts)) for t in line.split()[1:]])
                except ValueError:
                    raise MeshError(f"{p}:{lineno}: bad face index") from None
    if not verts:
        raise MeshError(f"{p}: empty mesh (no vertices)")
    return np.array(verts, dtype=np.float64), polys


def _read_off(p: Path) -> tuple[np.ndarray, list[list[int]]]:
    with open(p, encoding="utf-8", errors="replace") as fh:
        tokens_lines = [ln.split("#", 1)[0].split() for ln in fh]
    lines = [t for t in tokens_lines if t]
    if not lines:
        raise MeshError(f"{p}: empty file")
    head = lines[0]
    if not head[0].upper().endswith("OFF"):
        raise MeshError(f"{p}: not an OFF file (missing OFF header)")
    counts = head[1:] if len(head) > 1 else lines[1]
    start = 1 if len(head) > 1 else 2
    try:
        nv, nf = int(counts[0]), int(counts[1])
    except (IndexError, ValueError):
        raise MeshError(f"{p}: bad OFF header counts") from None
    body = lines[start:]
    if len(body) < nv + nf:
        raise MeshError(f"{p}: truncated OFF file: header says {nv} vertices and {nf} faces")
    try:
        V = np.array([[float(x) for x in ln[:3]] for ln in body[:nv]], dtype=np.float64)
        polys = []
        for ln in body[nv : nv + nf]:
            k = int(ln[0])
            polys.append([int(x) for x in ln[1 : 1 + k]])
    except ValueError:
        raise MeshError(f"{p}: bad number in OFF body") from None
    if V.shape != (nv, 3):
        raise MeshError(f"{p}: OFF vertices need 3 coordinates")
    return V, polys


def _read_trimesh(p: Path, fmt: str) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    loaded = trimesh.load(str(p), file_type=fmt, process=False, force="scene")
    meshes = []
    for node in loaded.graph.nodes_geometry:
        transform, name = loaded.graph[node]
        geom = loaded.geometry[name]
        if isinstance(geom, trimesh.Trimesh) and len(geom.faces):
            meshes.append(geom.copy().apply_transform(transform))
    if not meshes:
        raise MeshError(f"{p}: empty mesh (no triangles)")
    offsets = np.cumsum([0] + [len(m.vertices) for m in meshes])
    V = np.concatenate([np.asarray(m.vertices, dtype=np.float64) for m in meshes])
    F = np.concatenate([np.asarray(m.faces, dtype=np.int64) + o for m, o in zip(meshes, offsets)])
    return V, F


def _triangulate(polys, p: Path) -> tuple[np.ndarray, int]:
    """Fan-triangulate polygons; returns (m, 3) int64 and the polygon count."""
    if isinstance(polys, np.ndarray):
        return polys.astype(np.int64).reshape(-1, 3), 0
    tris: list[list[int]] = []
    n_polygons = 0
    for poly in polys:
        if len(poly) < 3:
            raise MeshError(f"{p}: a face has only {len(poly)} corners")
        if len(poly) > 3:
            n_polygons += 1
        tris.extend([poly[0], poly[i], poly[i + 1]] for i in range(1, len(poly) - 1))
    return np.array(tris, dtype=np.int64).reshape(-1, 3), n_polygons


# --- writers ----------------------------------------------------------------


def _obj_bytes(V: np.ndarray, F: np.ndarray) -> bytes:
    lines = ["# written by meshfix"]
    lines += [f"v {x!r} {y!r} {z!r}" for x, y, z in V.tolist()]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in F.tolist()]
    return ("\n".join(lines) + "\n").encode()


def _off_bytes(V: np.ndarray, F: np.ndarray) -> bytes:
    lines = ["OFF", f"{len(V)} {len(F)} 0"]
    lines += [f"{x!r} {y!r} {z!r}" for x, y, z in V.tolist()]
    lines += [f"3 {a} {b} {c}" for a, b, c in F.tolist()]
    return ("\n".join(lines) + "\n").encode()

"""Reading and writing meshes: every format through one door, writes atomic.

OBJ, OFF, STL and PLY are parsed here (PLY with trimesh's own header and body
parsers) so that UV or normal seams never split vertices, polygons are
fan-triangulated in file order and counted, and a corrupt file always gives a
clear message. GLB/glTF and 3MF go through trimesh with ``process=False``;
scenes are flattened with their node transforms, and they are written by trimesh. Vertices with bit-identical
coordinates are then welded (STL files are soups until welded).
"""

from __future__ import annotations

import os
import re
import stat
import tempfile
import warnings
from pathlib import Path

import numpy as np

from meshfix._validate import mesh_arrays
from meshfix.errors import MeshError, MeshfixWarning, OptionError, UncertifiedWarning
from meshfix.mesh import Mesh

READ_FORMATS = ("obj", "off", "ply", "stl", "glb", "gltf", "3mf")
WRITE_FORMATS = ("obj", "off", "ply", "stl", "glb", "gltf", "3mf")
TEXT_FORMATS = ("obj", "off", "gltf")
FLOAT32_FORMATS = ("stl", "glb", "gltf")
"""Writable formats that store coordinates as float32 (the others keep float64 exactly)."""
MAX_INDEX = 2**62
"""A vertex index beyond this (in any file) refers to no vertex a mesh could have."""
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
        ``V (n, 3) float64``, ``F (m, 3) int64``. Polygons are fan-triangulated
        (``Mesh.polygons_triangulated`` counts them); degenerate faces are kept.

    Raises
    ------
    MeshError
        For a missing path, a directory, an unreadable, corrupt or empty file,
        an unknown extension, NaN/inf coordinates, bad indices, or too many faces.

    Example
    -------
    >>> mesh = read_mesh("examples/torus_holes.obj")  # doctest: +SKIP
    >>> mesh.F.shape, mesh.welded_vertices  # doctest: +SKIP
    ((2238, 3), 0)
    """
    if max_faces is not None and max_faces < 1:
        raise OptionError("max_faces", f"must be a positive number of faces, got {max_faces}")
    p = Path(path)
    fmt = p.suffix.lower().lstrip(".")
    st = _stat(p)
    if fmt not in READ_FORMATS:
        shown = f"'.{fmt}'" if fmt else "(no extension)"
        raise MeshError(f"{p}: unknown mesh format {shown} (readable: {', '.join(READ_FORMATS)})")
    if st.st_size == 0:
        raise MeshError(f"{p}: empty file")
    try:
        if fmt in TEXT_FORMATS:
            _refuse_binary(p, fmt)
        if fmt == "obj":
            V, polys = _read_obj(p, max_faces)
        elif fmt == "off":
            V, polys = _read_off(p, max_faces)
        elif fmt == "stl":
            V, polys = _read_stl(p, max_faces)
        elif fmt == "ply":
            V, polys = _read_ply(p, max_faces)
        else:
            V, polys = _read_trimesh(p, fmt)
    except MeshError:
        raise
    except PermissionError:
        raise MeshError(f"{p}: cannot read: permission denied") from None
    except OSError as exc:
        raise MeshError(f"{p}: cannot read: {exc.strerror or exc}") from None
    except Exception as exc:  # a corrupt file can make a third-party parser raise anything
        raise MeshError(
            f"{p}: corrupt or unsupported {fmt.upper()} file ({type(exc).__name__}: {exc})"
        ) from None

    V = np.asarray(V, dtype=np.float64).reshape(-1, 3)
    F, n_polygons = _triangulate(polys, p)
    if len(V) == 0:
        raise MeshError(f"{p}: empty mesh (no vertices)")
    if len(F) == 0:
        raise MeshError(f"{p}: empty mesh (no faces)")
    if max_faces is not None and len(F) > max_faces:
        raise MeshError(_too_many(p, len(F), max_faces))
    if not np.isfinite(V).all():
        bad = int((~np.isfinite(V)).any(axis=1).sum())
        raise MeshError(f"{p}: {bad} vertices have NaN or inf coordinates")
    if F.min() < 0:
        raise MeshError(f"{p}: negative vertex index {F.min()} in faces")
    if F.max() >= len(V):
        raise MeshError(
            f"{p}: face refers to vertex {F.max()} but there are only {len(V)} vertices"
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

    ``-0.0`` and ``0.0`` count as the same coordinate; nothing else within any
    tolerance is merged.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64

    Returns
    -------
    V : (n', 3) float64
        Unique vertices in order of first appearance in the input ``V``.
    F : (m, 3) int64
        Faces re-indexed into the new ``V``.
    welded : int
        ``n - n'``.

    Example
    -------
    >>> V, F, k = weld_vertices([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 0, 0]], [[0, 1, 2], [3, 2, 1]])
    >>> F.tolist(), k
    ([[0, 1, 2], [1, 2, 1]], 1)
    """
    V = np.ascontiguousarray(V, dtype=np.float64).reshape(-1, 3) + 0.0  # folds -0.0 into 0.0
    F = np.asarray(F, dtype=np.int64)
    keys = V.view(np.dtype((np.void, V.dtype.itemsize * 3))).ravel()
    _, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
    order = np.argsort(first)  # keep vertices in the order they first appear
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    V_new = V[first[order]]
    F_new = rank[inverse.ravel()][F]
    return V_new, F_new.astype(np.int64), len(V) - len(V_new)


def write_mesh(path, mesh, *, certified: bool | None = None, force: bool = False) -> Path:
    """Write a mesh atomically; the format comes from the extension.

    The data go to a temporary file in the same folder, which is then renamed
    over ``path``, so a reader never sees a half-written file. OBJ, OFF, PLY and 3MF
    keep every float64 coordinate exactly (PLY as binary ``double``, 3MF as decimal
    text); STL, GLB and glTF store float32 by format (a glTF file embeds its buffer).

    Parameters
    ----------
    path : str or Path
        Destination ending in one of :data:`WRITE_FORMATS`.
    mesh : Mesh, meshfix.Repair, trimesh.Trimesh or (V, F)
        A :class:`meshfix.Repair` that failed its certificate is refused unless
        ``force``; with ``force`` it is written with an
        :class:`~meshfix.errors.UncertifiedWarning`.
    certified : bool, optional
        The mesh passed :func:`meshfix.extract.certify.certify`; the file must pass it
        too. For a float32 format the rounded mesh is certified again, and the write is
        refused when rounding broke it. Default: a Repair's own ``certified``, else False.
    force : bool
        Write a Repair that failed its certificate.

    Raises
    ------
    MeshError
        For an unknown extension, when ``path`` is the file ``mesh`` was read from, for
        an uncertified Repair without ``force``, or when a certified mesh does not
        survive the format's float32 coordinates.

    Example
    -------
    >>> write_mesh("fixed.ply", meshfix.repair(trimesh.load("scan.stl")))  # doctest: +SKIP
    """
    p = Path(path)
    fmt = p.suffix.lower().lstrip(".")
    check_write_format(fmt, p)
    mesh, certified = _writable(mesh, certified, force, p)
    if mesh.path is not None and p.exists() and p.resolve() == Path(mesh.path):
        raise MeshError(f"{p}: refusing to overwrite the input file")
    if not p.parent.exists():
        raise MeshError(f"{p.parent}: output folder does not exist")
    atomic_write_bytes(p, mesh_bytes(mesh, fmt, certified=certified, name=p))
    return p


def check_write_format(fmt: str, where="output") -> None:
    """Raise :class:`MeshError` unless ``fmt`` (an extension without the dot) is writable."""
    if fmt not in WRITE_FORMATS:
        shown = f"'.{fmt}'" if fmt else "(no extension)"
        raise MeshError(f"{where}: cannot write format {shown} (writable: {', '.join(WRITE_FORMATS)})")


def mesh_bytes(mesh, fmt: str, *, certified: bool = False, name="output") -> bytes:
    """The file contents of ``mesh`` in format ``fmt``, as :func:`write_mesh` writes them.

    For writing to a stream (``meshfix repair -o - --format ply``). ``certified`` and
    ``name`` (shown in messages) as in :func:`write_mesh`; ``mesh`` a Mesh or (V, F).
    """
    check_write_format(fmt, name)
    if not isinstance(mesh, Mesh):
        mesh = Mesh(*mesh_arrays(mesh))
    if certified and fmt in FLOAT32_FORMATS:
        check_float32(Path(str(name)), fmt, mesh.V, mesh.F)
    if fmt == "stl":
        _warn_coincident(Path(str(name)), mesh.V, mesh.F)
    if fmt == "off":
        return _off_bytes(mesh.V, mesh.F)
    if fmt == "obj":
        return _obj_bytes(mesh.V, mesh.F)
    if fmt == "ply":
        return _ply_bytes(mesh.V, mesh.F)
    import trimesh

    tm = trimesh.Trimesh(vertices=mesh.V, faces=mesh.F, process=False)
    if fmt == "gltf":  # one self-contained file: the buffer embedded as a data URI
        from trimesh.exchange.gltf import export_gltf

        return export_gltf(trimesh.Scene(tm), embed_buffers=True)["model.gltf"]
    try:
        data = tm.export(file_type=fmt)
    except ImportError as exc:
        raise MeshError(f"{name}: writing {fmt.upper()} needs an extra package ({exc})") from None
    return data.encode() if isinstance(data, str) else data


def _writable(mesh, certified, force: bool, p: Path) -> tuple[Mesh, bool]:
    """``mesh`` as a Mesh and whether it is certified; refuses an uncertified Repair unless forced."""
    report = getattr(mesh, "report", None)
    if isinstance(report, dict) and "certificate" in report:  # a meshfix.Repair, by duck type
        ok = bool(report["certificate"].get("ok"))
        if not ok:
            failed = ", ".join(report["certificate"].get("failed", [])) or "unknown"
            if not force:
                raise MeshError(f"{p}: the repair failed its certificate ({failed}); not written "
                                "(force=True writes it anyway)")
            warnings.warn(f"{p}: writing a repair that failed its certificate ({failed})",
                          UncertifiedWarning, stacklevel=3)
        certified = ok if certified is None else certified
    if not isinstance(mesh, Mesh):
        mesh = Mesh(*mesh_arrays(mesh))
    return mesh, bool(certified)


def atomic_write_bytes(path, data: bytes) -> None:
    """Write ``data`` to a temporary file beside ``path``, then rename it over ``path``."""
    p = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        # mkstemp makes the file private (0600); give it the mode a plain open() would
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, p)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


# --- checks -----------------------------------------------------------------


def check_regular_file(path, what: str = "file") -> os.stat_result:
    """The ``stat`` of ``path``, or a :class:`MeshError` that says why it cannot be read as ``what``:
    missing, not accessible, a folder, or not a regular file (a device such as /dev/null or a FIFO,
    which would read as empty or block)."""
    return _stat(Path(path), what)


def _stat(p: Path, what: str = "mesh file") -> os.stat_result:
    try:
        st = p.stat()
    except FileNotFoundError:
        raise MeshError(f"{p}: no such file") from None
    except PermissionError:
        raise MeshError(f"{p}: cannot access: permission denied") from None
    except OSError as exc:
        raise MeshError(f"{p}: cannot access: {exc.strerror or exc}") from None
    if stat.S_ISDIR(st.st_mode):
        raise MeshError(f"{p}: is a directory, not a {what}")
    if not stat.S_ISREG(st.st_mode):
        # a FIFO or device would block or never end
        raise MeshError(f"{p}: not a regular file (a device or a pipe), not a {what}")
    return st


def _too_many(p: Path, n: int | None, max_faces: int) -> str:
    """Message for too many faces; ``n`` None when parsing stopped at the limit."""
    count = "more faces than" if n is None else f"{n} faces is more than"
    return f"{p}: {count} the limit of {max_faces} (raise it with --max-faces)"


def _refuse_binary(p: Path, fmt: str) -> None:
    with open(p, "rb") as fh:
        head = fh.read(4096)
    if b"\0" in head:
        raise MeshError(f"{p}: corrupt {fmt.upper()} file (binary data in a text format)")


# --- readers ----------------------------------------------------------------


def _obj_index(token: str, n: int, p: Path, lineno: int) -> int:
    try:
        i = int(token.split("/", 1)[0])
    except ValueError:
        raise MeshError(f"{p}:{lineno}: bad face index {token!r}") from None
    if abs(i) > MAX_INDEX:
        raise MeshError(f"{p}:{lineno}: face index {i} is past any vertex count")
    if i > 0:
        return i - 1
    if i == 0:
        raise MeshError(f"{p}:{lineno}: face index 0 (OBJ indices start at 1)")
    if n + i < 0:
        # negative OBJ indices count back from the last vertex read so far
        raise MeshError(f"{p}:{lineno}: negative face index {i} points before the first vertex")
    return n + i


def _obj_face(parts: list[str], n: int, p: Path, lineno: int) -> list[int]:
    """0-based corners of one ``f`` line: plain positive indices at once, others by :func:`_obj_index`."""
    try:
        idx = [int(t) for t in parts[1:]]
    except ValueError:  # v/vt/vn tokens or a bad index
        idx = None
    if idx and min(idx) > 0 and max(idx) <= MAX_INDEX:
        return [i - 1 for i in idx]
    return [_obj_index(t, n, p, lineno) for t in parts[1:]]


def _read_obj(p: Path, max_faces: int | None) -> tuple[np.ndarray, list[list[int]]]:
    """Positions and polygons from ``v`` and ``f`` lines; ``vt``/``vn`` indices are ignored."""
    plain = _read_plain_obj(p, max_faces)
    if plain is not None:
        return plain
    verts: list[list[float]] = []
    polys: list[list[int]] = []
    n_tris = 0
    with open(p, encoding="utf-8", errors="replace") as fh:
        for lineno, line in enumerate(fh, 1):
            parts = line.split()
            if not parts:
                continue
            if parts[0] == "v":
                if len(parts) < 4:
                    raise MeshError(f"{p}:{lineno}: vertex needs 3 coordinates")
                try:
                    verts.append([float(parts[1]), float(parts[2]), float(parts[3])])
                except ValueError:
                    raise MeshError(f"{p}:{lineno}: bad vertex coordinates") from None
            elif parts[0] == "f":
                polys.append(_obj_face(parts, len(verts), p, lineno))
                n_tris += max(len(parts) - 3, 1)
                if max_faces is not None and n_tris > max_faces:
                    raise MeshError(_too_many(p, None, max_faces))
    return np.array(verts, dtype=np.float64).reshape(-1, 3), polys


_PLAIN_V = re.compile(rb"^v +(\S+ +\S+ +\S+) *$", re.M)
_PLAIN_F = re.compile(rb"^f +(\S+ +\S+ +\S+) *$", re.M)


def _read_plain_obj(p: Path, max_faces: int | None) -> tuple[np.ndarray, np.ndarray] | None:
    """V (n, 3) and F (m, 3) of an OBJ whose only ``v`` and ``f`` lines are ``v x y z`` and
    ``f i j k`` with plain positive indices, converted by numpy at once (0.05 s on a 70k-face file,
    2 s line by line); None for any other file, which the line reader then reads (and names its bad
    lines)."""
    with open(p, "rb") as fh:
        text = b"\n" + fh.read()
    if any(s in text for s in (b"\n ", b"\n\t", b"\nv\t", b"\nf\t", b"\r")):
        return None  # indented or tab-separated records, or CR line ends: the line reader
    v = _PLAIN_V.findall(text)  # the payloads of the lines of exactly three tokens after "v"
    f = _PLAIN_F.findall(text)
    if len(v) != text.count(b"\nv ") or len(f) != text.count(b"\nf "):
        return None  # some v or f line has more or fewer than three numbers
    if max_faces is not None and len(f) > max_faces:
        return None
    faces = b" ".join(f)
    if b"/" in faces or b"-" in faces:
        return None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # text numpy cannot read to its end warns: read by lines then
            V = np.fromstring(b" ".join(v), dtype=np.float64, sep=" ")
            F = np.fromstring(faces, dtype=np.int64, sep=" ") - 1
    except (ValueError, OverflowError, DeprecationWarning):
        return None
    if len(V) != 3 * len(v) or len(F) != 3 * len(f):
        return None
    V, F = V.reshape(-1, 3), F.reshape(-1, 3)
    if len(F) and (F.min() < 0 or F.max() > MAX_INDEX):
        return None
    return V, F


def _read_off(p: Path, max_faces: int | None) -> tuple[np.ndarray, list[list[int]]]:
    with open(p, encoding="utf-8", errors="replace") as fh:
        tokens_lines = [ln.split("#", 1)[0].split() for ln in fh]
    lines = [t for t in tokens_lines if t]
    if not lines:
        raise MeshError(f"{p}: empty mesh (no OFF header)")
    head = lines[0]
    if not head[0].upper().endswith("OFF"):
        raise MeshError(f"{p}: not an OFF file (missing OFF header)")
    counts = head[1:] if len(head) > 1 else (lines[1] if len(lines) > 1 else [])
    start = 1 if len(head) > 1 else 2
    try:
        nv, nf = int(counts[0]), int(counts[1])
    except (IndexError, ValueError):
        raise MeshError(f"{p}: bad OFF header counts") from None
    if nv < 0 or nf < 0:
        raise MeshError(f"{p}: bad OFF header counts ({nv} vertices, {nf} faces)")
    if max_faces is not None and nf > max_faces:
        raise MeshError(_too_many(p, nf, max_faces))
    body = lines[start:]
    if len(body) < nv + nf:
        raise MeshError(f"{p}: truncated OFF file: header says {nv} vertices and {nf} faces")
    try:
        V = np.array([[float(x) for x in ln[:3]] for ln in body[:nv]], dtype=np.float64)
        polys = []
        for ln in body[nv : nv + nf]:
            k = int(ln[0])
            if len(ln) < 1 + k:
                raise MeshError(f"{p}: OFF face says {k} corners but lists {len(ln) - 1}")
            polys.append([int(x) for x in ln[1 : 1 + k]])
    except ValueError:
        raise MeshError(f"{p}: bad number in OFF body") from None
    if nv and V.shape != (nv, 3):
        raise MeshError(f"{p}: OFF vertices need 3 coordinates")
    return V.reshape(-1, 3), polys


def _read_stl(p: Path, max_faces: int | None) -> tuple[np.ndarray, np.ndarray]:
    """A binary STL is recognised by its exact size (84 + 50 n bytes), else ASCII."""
    size = p.stat().st_size
    with open(p, "rb") as fh:
        head = fh.read(84)
    n = int(np.frombuffer(head[80:84], dtype="<u4")[0]) if len(head) == 84 else -1
    if n >= 0 and size == 84 + 50 * n:
        if max_faces is not None and n > max_faces:
            raise MeshError(_too_many(p, n, max_faces))
        rec = np.dtype([("normal", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
        data = np.fromfile(p, dtype=rec, count=n, offset=84)
        V = data["v"].reshape(-1, 3).astype(np.float64)
        return V, np.arange(len(V), dtype=np.int64).reshape(-1, 3)
    if not head.lstrip()[:5].lower() == b"solid":
        raise MeshError(
            f"{p}: corrupt STL file: not ASCII, and a binary STL of {n} triangles would be "
            f"{84 + 50 * max(n, 0)} bytes, not {size}"
        )
    coords: list[list[str]] = []
    ended = False
    with open(p, encoding="ascii", errors="replace") as fh:
        for lineno, line in enumerate(fh, 1):
            parts = line.split()
            if parts and parts[0].lower() == "endsolid":
                ended = True
            elif parts and parts[0].lower() == "vertex":
                if len(parts) != 4:
                    raise MeshError(f"{p}:{lineno}: ASCII STL vertex needs 3 coordinates")
                coords.append(parts[1:])
                if max_faces is not None and len(coords) > 3 * max_faces:
                    raise MeshError(_too_many(p, None, max_faces))
    if not ended:
        raise MeshError(f"{p}: truncated ASCII STL: no 'endsolid' line")
    if len(coords) % 3:
        raise MeshError(f"{p}: corrupt ASCII STL: {len(coords)} vertices is not a multiple of 3")
    try:
        V = np.array(coords, dtype=np.float64).reshape(-1, 3)
    except ValueError:
        raise MeshError(f"{p}: corrupt ASCII STL: bad vertex coordinates") from None
    return V, np.arange(len(V), dtype=np.int64).reshape(-1, 3)


def _read_ply(p: Path, max_faces: int | None):
    """PLY through trimesh's parsers, skipping its loader, which splits UV seams and reorders polygons."""
    from trimesh.exchange import ply

    with open(p, "rb") as fh:
        elements, is_ascii, _ = ply._parse_header(fh)
        n = int(elements.get("face", {}).get("length", 0))
        if max_faces is not None and n > max_faces:
            # polygons give at least one triangle each: refuse before reading the body
            raise MeshError(_too_many(p, n, max_faces))
        (ply._ply_ascii if is_ascii else ply._ply_binary)(elements, fh)
    if "vertex" not in elements:
        raise MeshError(f"{p}: PLY file has no vertex element")
    vdata = elements["vertex"]["data"]
    try:
        V = np.stack([np.asarray(vdata[k], dtype=np.float64) for k in "xyz"], axis=1)
    except (KeyError, ValueError):
        raise MeshError(f"{p}: PLY vertices lack x, y, z properties") from None
    if "face" not in elements:
        return V, []
    fdata = elements["face"]["data"]
    for name in ("vertex_indices", "vertex_index"):
        if isinstance(fdata, dict) and name in fdata:
            faces = fdata[name]
            break
        if isinstance(fdata, np.ndarray) and fdata.dtype.names and name in fdata.dtype.names:
            faces = fdata[name]["f1"]
            break
    else:
        raise MeshError(f"{p}: PLY faces lack a vertex_indices property")
    if isinstance(faces, np.ndarray) and faces.dtype != object:
        return V, faces.astype(np.int64).reshape(len(faces), -1)
    return V, [list(map(int, f)) for f in faces]


def _read_trimesh(p: Path, fmt: str) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    if fmt not in trimesh.available_formats():
        raise MeshError(f"{p}: reading {fmt.upper()} needs extra packages: pip install lxml networkx")
    loaded = trimesh.load(str(p), file_type=fmt, process=False, force="scene")
    meshes = []
    for node in loaded.graph.nodes_geometry:
        transform, name = loaded.graph[node]
        geom = loaded.geometry[name]
        if isinstance(geom, trimesh.Trimesh) and len(geom.faces):
            V = np.asarray(geom.vertices, dtype=np.float64)
            V = V @ transform[:3, :3].T + transform[:3, 3]
            meshes.append((V, np.asarray(geom.faces, dtype=np.int64)))
    if not meshes:
        return np.zeros((0, 3)), []
    offsets = np.cumsum([0] + [len(V) for V, _ in meshes])
    V = np.concatenate([V for V, _ in meshes])
    F = np.concatenate([F + o for (_, F), o in zip(meshes, offsets)])
    return V, F


def _triangulate(polys, p: Path) -> tuple[np.ndarray, int]:
    """Fan-triangulate polygons in file order; returns (m, 3) int64 and the polygon count."""
    if isinstance(polys, np.ndarray):
        k = polys.shape[1] if polys.ndim == 2 else 3
        if k < 3:
            raise MeshError(f"{p}: faces have only {k} corners")
        fan = np.stack([np.zeros(k - 2, int), np.arange(1, k - 1), np.arange(2, k)], 1)  # (k-2, 3)
        tris = polys.reshape(-1, k)[:, fan].reshape(-1, 3)
        return tris.astype(np.int64), len(polys) if k > 3 else 0
    if all(len(poly) == 3 for poly in polys):  # triangles only: no fan to build
        try:
            return np.array(polys, dtype=np.int64).reshape(-1, 3), 0
        except OverflowError:
            pass  # the loop below names the index
    tris: list[list[int]] = []
    n_polygons = 0
    for poly in polys:
        if len(poly) < 3:
            raise MeshError(f"{p}: a face has only {len(poly)} corners")
        if len(poly) > 3:
            n_polygons += 1
        tris.extend([poly[0], poly[i], poly[i + 1]] for i in range(1, len(poly) - 1))
    try:
        return np.array(tris, dtype=np.int64).reshape(-1, 3), n_polygons
    except OverflowError:  # an index past int64 (e.g. 99999999999999999999) refers to no vertex
        big = max((i for t in tris for i in t), key=abs)
        raise MeshError(f"{p}: face refers to vertex {big}, past any vertex count") from None


# --- writers ----------------------------------------------------------------


def _obj_bytes(V: np.ndarray, F: np.ndarray) -> bytes:
    lines = ["# written by meshfix"]
    lines += [f"v {x!r} {y!r} {z!r}" for x, y, z in V.tolist()]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in F.tolist()]
    return ("\n".join(lines) + "\n").encode()


def _ply_bytes(V: np.ndarray, F: np.ndarray) -> bytes:
    """Binary little-endian PLY with double coordinates, so nothing is rounded."""
    V = np.ascontiguousarray(V, dtype="<f8").reshape(-1, 3)
    faces = np.empty(len(F), dtype=[("n", "u1"), ("v", "<i4", (3,))])
    faces["n"] = 3
    faces["v"] = F
    header = ("ply\nformat binary_little_endian 1.0\ncomment written by meshfix\n"
              f"element vertex {len(V)}\nproperty double x\nproperty double y\nproperty double z\n"
              f"element face {len(F)}\nproperty list uchar int vertex_indices\nend_header\n")
    return header.encode() + V.tobytes() + faces.tobytes()


class TopologyLostWarning(MeshfixWarning):
    """A write to a format without topology (STL) of a mesh whose distinct vertices share positions."""


def _warn_coincident(p: Path, V: np.ndarray, F: np.ndarray) -> None:
    """Warn when STL, which has no topology (every reader welds by position), would join
    distinct vertices at one position: where a solid touches itself along an edge or at a
    vertex, the welded file has a non-manifold edge or vertex."""
    import warnings

    from meshfix.extract.contacts import coincident_check

    if len(F) == 0:
        return
    c = coincident_check(V, F)
    if c["groups"]:
        warnings.warn(f"{p}: STL has no topology: readers weld the {c['vertices']} coincident vertices "
                      f"({c['kind']} contact: the solid touches itself), so they see non-manifold "
                      f"{'edges' if c['edge_contacts'] else 'vertices'}; PLY, OBJ or OFF keep them apart",
                      TopologyLostWarning, stacklevel=4)


def check_float32(p: Path, fmt: str, V: np.ndarray, F: np.ndarray) -> None:
    """Refuse a float32 write that would break a certified mesh: certify it as rounded."""
    from meshfix.extract.certify import certify

    V32 = np.asarray(V, dtype=np.float32).astype(np.float64)
    if np.array_equal(V32, V):
        return
    cert = certify(V32, F)
    if not cert["ok"]:
        raise MeshError(
            f"{p}: the mesh does not survive .{fmt}'s float32 coordinates "
            f"(as rounded it fails: {', '.join(cert['failed'])}); write .ply, .obj or .off, which keep "
            "float64, or move the mesh toward the origin"
        )


def _off_bytes(V: np.ndarray, F: np.ndarray) -> bytes:
    lines = ["OFF", f"{len(V)} {len(F)} 0"]
    lines += [f"{x!r} {y!r} {z!r}" for x, y, z in V.tolist()]
    lines += [f"3 {a} {b} {c}" for a, b, c in F.tolist()]
    return ("\n".join(lines) + "\n").encode()

"""Which files a batch reads, and the one safe output name each of them gets.

INPUTS are files, directories (searched recursively for mesh extensions) or
glob patterns. Every input gets a relative output path that

* stays inside OUTDIR whatever the input name holds (``..``, absolute paths,
  control characters, a leading dot);
* keeps the folder structure below a directory input or a glob's fixed prefix;
* is unique: inputs whose names would collide (``a.obj`` and ``a.stl``, or two
  folders with the same file name) get a short hash of their resolved input
  path appended, so the name depends only on the input, never on the order of
  arrival;
* never names an input file.
"""

from __future__ import annotations

import glob
import hashlib
import os
import unicodedata
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

from meshfix.errors import MeshError
from meshfix.io import READ_FORMATS, WRITE_FORMATS

MAX_COMPONENT_CHARS = 120
"""Longest file or folder name written (well under the usual 255-byte limit, even in UTF-8)."""

_UNSAFE = set('/\\:*?"<>|') | {chr(c) for c in range(32)} | {"\x7f"}


@dataclass(frozen=True)
class InputFile:
    """One input of a batch.

    Attributes
    ----------
    path : Path
        The resolved input file; for a broken symbolic link, the link itself
        (its folder resolved), which the batch records as a failed input.
    rel : PurePosixPath
        Its name relative to the directory or glob prefix it was found under
        (just the file name for an input given as a file). Not yet sanitized.
    """

    path: Path
    rel: PurePosixPath


def expand_inputs(inputs, *, exclude=None) -> list[InputFile]:
    """Expand files, directories and glob patterns into a list of input files.

    Parameters
    ----------
    inputs : sequence of str or Path
        Files (kept whatever their extension, so that a bad one is reported),
        directories (searched recursively; only files with a readable mesh
        extension, see ``meshfix.io.READ_FORMATS``) or glob patterns (``**``
        matches folders recursively). Broken symbolic links are kept (named
        ones always, found ones when their name has a mesh extension), so
        that the batch records them as failed instead of passing over them.
    exclude : Path or None
        A folder whose contents are never picked up from directories or globs,
        typically OUTDIR, so that a rerun does not repair its own outputs.

    Returns
    -------
    list of InputFile
        In argument order, sorted within each directory or glob; a file named
        twice is kept once, at its first place.

    Raises
    ------
    MeshError
        For an input that is neither a file, a directory nor a glob with matches.

    Example
    -------
    >>> files = expand_inputs(["scans/", "extra/*.stl"])  # doctest: +SKIP
    """
    excluded = Path(exclude).resolve() if exclude is not None else None
    seen: set[Path] = set()
    out: list[InputFile] = []

    def add(path: Path, rel: PurePosixPath, explicit: bool) -> None:
        resolved = path.parent.resolve() / path.name if _is_broken_link(path) else path.resolve()
        if resolved in seen:
            return
        if not explicit and excluded is not None and resolved.is_relative_to(excluded):
            return
        seen.add(resolved)
        out.append(InputFile(resolved, rel))

    for item in inputs:
        text = os.fspath(item)
        p = Path(text)
        if p.is_file() or _is_broken_link(p):
            add(p, PurePosixPath(p.name), explicit=True)
        elif p.is_dir():
            for f in _walk_meshes(p):
                add(f, PurePosixPath(*f.relative_to(p).parts), explicit=False)
        elif glob.has_magic(text):
            base = _glob_base(text)
            matches = sorted(glob.glob(text, recursive=True))
            files = [Path(m) for m in matches if _is_mesh(Path(m)) and (Path(m).is_file() or _is_broken_link(Path(m)))]
            if not files:
                raise MeshError(f"{text}: the pattern matches no mesh files")
            for f in files:
                add(f, _relative(f, base), explicit=False)
        else:
            raise MeshError(f"{text}: no such file or directory")
    return out


def output_names(files, *, fmt: str, outdir=None) -> list[PurePosixPath]:
    """Give each input a safe, unique output path relative to OUTDIR.

    Parameters
    ----------
    files : sequence of InputFile
    fmt : str
        Output format, one of ``meshfix.io.WRITE_FORMATS``; it becomes the extension.
    outdir : Path or None
        When given, a name that would land on one of the input files is
        tagged like a collision, so that an input is never overwritten.

    Returns
    -------
    list of PurePosixPath
        One relative path per input, in the same order. No component is empty,
        ``.`` or ``..`` or starts with a dot; no two paths are equal (compared
        case-insensitively, for case-insensitive file systems).

    Example
    -------
    >>> names = output_names(expand_inputs(["a.obj", "b/a.stl"]), fmt="ply")  # doctest: +SKIP
    >>> [str(n) for n in names]  # doctest: +SKIP
    ['a-3f2a9c1e.ply', 'a-9be04d27.ply']
    """
    if fmt not in WRITE_FORMATS:
        raise MeshError(f"cannot write format '{fmt}' (writable: {', '.join(WRITE_FORMATS)})")
    names = [_safe_rel(f.rel, fmt) for f in files]
    counts: dict[str, int] = {}
    for n in names:
        counts[_key(n)] = counts.get(_key(n), 0) + 1
    inputs = {f.path for f in files}
    root = Path(outdir).resolve() if outdir is not None else None

    def clashes(n: PurePosixPath) -> bool:
        if counts[_key(n)] > 1:
            return True
        return root is not None and (root / Path(*n.parts)).resolve() in inputs

    names = [_with_suffix_tag(n, _path_tag(f.path)) if clashes(n) else n for n, f in zip(names, files)]
    # A tagged name can still meet an untagged one (an input literally named
    # "a-3f2a9c1e.obj"); number the later ones in input order.
    taken: set[str] = set()
    final = []
    for n in names:
        candidate, i = n, 1
        while _key(candidate) in taken or (
            root is not None and (root / Path(*candidate.parts)).resolve() in inputs
        ):
            i += 1
            candidate = _with_suffix_tag(n, str(i))
        taken.add(_key(candidate))
        final.append(candidate)
    return final


def resolve_output(outdir: Path, rel: PurePosixPath, inputs: set[Path]) -> Path:
    """``outdir / rel`` as an absolute path, refusing anything outside ``outdir`` or an input.

    Raises
    ------
    MeshError
        When the path would leave ``outdir`` (for example through a symbolic
        link inside it) or is one of the input files.
    """
    root = outdir.resolve()
    target = (root / Path(*rel.parts)).resolve()
    if not target.is_relative_to(root) or target == root:
        raise MeshError(f"{rel}: output path would leave {outdir}")
    if target in inputs:
        raise MeshError(f"{target}: output name is an input file; refusing to overwrite it")
    return target


# --- helpers ----------------------------------------------------------------


def _is_mesh(p: Path) -> bool:
    return p.suffix.lower().lstrip(".") in READ_FORMATS


def _is_broken_link(p: Path) -> bool:
    return p.is_symlink() and not p.exists()


def _walk_meshes(root: Path) -> list[Path]:
    found = []
    # os.walk does not follow symbolic links to folders, so a link loop cannot trap the walk.
    for dirpath, dirnames, filenames in os.walk(root):
        dirnames.sort()
        for name in sorted(filenames):
            f = Path(dirpath) / name
            if _is_mesh(f) and (f.is_file() or _is_broken_link(f)):
                found.append(f)
    return found


def _glob_base(pattern: str) -> Path:
    """The longest leading folder of ``pattern`` that holds no wildcard."""
    parts = Path(pattern).parts
    fixed = []
    for part in parts[:-1]:
        if glob.has_magic(part):
            break
        fixed.append(part)
    return Path(*fixed) if fixed else Path(".")


def _relative(f: Path, base: Path) -> PurePosixPath:
    try:
        return PurePosixPath(*f.resolve().relative_to(base.resolve()).parts)
    except ValueError:  # the match went through '..' or a link: keep only the name
        return PurePosixPath(f.name)


def _sanitize(component: str) -> str:
    s = unicodedata.normalize("NFC", component)
    s = "".join("_" if c in _UNSAFE else c for c in s)
    s = s.strip().rstrip(".")
    if s in ("", ".", ".."):
        return "_"
    if s.startswith("."):
        # Hidden names are kept for temporary files; outputs stay visible.
        s = "_" + s[1:]
    return s[:MAX_COMPONENT_CHARS]


def _safe_rel(rel: PurePosixPath, fmt: str) -> PurePosixPath:
    folders = [_sanitize(p) for p in rel.parts[:-1] if p not in ("/", "")]
    name = rel.name
    stem = name[: -len(Path(name).suffix)] if Path(name).suffix else name
    stem = _sanitize(stem)[: MAX_COMPONENT_CHARS - len(fmt) - 12]
    return PurePosixPath(*folders, f"{stem}.{fmt}")


def _key(rel: PurePosixPath) -> str:
    return unicodedata.normalize("NFC", str(rel)).casefold()


def _path_tag(path: Path) -> str:
    return hashlib.sha1(os.fsencode(str(path))).hexdigest()[:8]


def _with_suffix_tag(rel: PurePosixPath, tag: str) -> PurePosixPath:
    return rel.with_name(f"{rel.stem}-{tag}{rel.suffix}")

"""Carrying a file's attributes through one repair, as ``meshfix repair`` and ``meshfix batch`` do.

:func:`carry_attributes` is :func:`~meshfix.attributes.transfer_attributes` fed by a
:class:`~meshfix.pipeline.Repair`'s face map, its report extended with what was dropped on
reading; :func:`carried_files` is :func:`~meshfix.attributes.attributed_files` with that report
completed by what the output format could not hold, refusing to write over the files the
attributes were read from.
"""

from __future__ import annotations

from pathlib import Path

from meshfix.attributes.model import Attributes
from meshfix.attributes.transfer import Transfer, transfer_attributes
from meshfix.attributes.write import attributed_files
from meshfix.errors import MeshError


def carry_attributes(mesh, attrs: Attributes, repair) -> Transfer:
    """The attributes of a repair's output faces, from its input's attributes and face map.

    Parameters
    ----------
    mesh : Mesh
        The repaired input (``repair(mesh)``).
    attrs : Attributes
        ``read_attributes(path, mesh)``.
    repair : Repair
        Its ``face_source`` and ``corner_bary`` carry the attributes; without them (a repair
        object of another kind) nothing is carried and every attribute is listed as dropped.

    Returns
    -------
    Transfer
        ``(attributes, report)``: the report of :func:`~meshfix.attributes.transfer_attributes`
        plus ``read_dropped``, the attributes the file had that could not be read
        (``attrs.dropped``). JSON-serializable.

    Example
    -------
    >>> mesh = read_mesh("asset.obj"); attrs = read_attributes("asset.obj", mesh)  # doctest: +SKIP
    >>> r = repair(mesh)  # doctest: +SKIP
    >>> out, report = carry_attributes(mesh, attrs, r)  # doctest: +SKIP
    >>> report["kept"], report["fill"]["uv_unmapped"]  # doctest: +SKIP
    (40, 0)
    """
    out, report = transfer_attributes(mesh.V, mesh.F, attrs, repair.V, repair.F,
                                      getattr(repair, "face_source", None), getattr(repair, "corner_bary", None))
    return Transfer(out, dict(report, read_dropped=[dict(d) for d in attrs.dropped]))


def carried_files(path, V, F, attrs: Attributes | None, report: dict, *, certified: bool = False,
                  protect=()) -> dict:
    """The files to write for a repaired mesh and its carried attributes, path -> bytes (the mesh's
    own file last); the formats' losses are appended to ``report["dropped"]``.

    Parameters
    ----------
    path : str or Path
        The mesh file; an OBJ's ``.mtl`` and textures go beside it.
    V, F, attrs, certified
        As in :func:`~meshfix.attributes.attributed_files`.
    report : dict
        The report of :func:`carry_attributes`, updated in place.
    protect : iterable of paths
        Files that must not be written over (the input and the files its attributes came from).

    Raises
    ------
    MeshError
        When a file to write is one of ``protect``, or as :func:`~meshfix.attributes.attributed_files`.
    """
    files, dropped = attributed_files(path, V, F, attrs, certified=certified)
    guarded = {Path(p).resolve() for p in protect}
    for target in files:
        if Path(target).resolve() in guarded:
            raise MeshError(f"{target}: would overwrite a file the input was read from; name another output")
    report["dropped"] = [*report["dropped"], *dropped]
    return files

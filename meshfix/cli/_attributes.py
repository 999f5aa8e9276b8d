"""The attributes of ``meshfix repair``: read with the input, carried by the repair's face map,
written with the output; what was dropped is said on stderr, one line each, and in the report.

The face map is ``Repair.face_source`` and ``Repair.corner_bary``; a repair without them (or a grid
method, whose faces are all new) carries nothing and says so.
"""

from __future__ import annotations

import warnings
from pathlib import Path

from meshfix.cli._common import check_distinct, stderr


def read_for_repair(path, mesh, fmt: str, args, out):
    """The input's attributes when the output can hold them (and --no-attributes is not given), else
    None. Fails before the work when an OBJ output's ``.mtl`` would overwrite a file of the input."""
    from meshfix.attributes import ATTRIBUTE_FORMATS, AttributeWarning, read_attributes

    if getattr(args, "no_attributes", False) or fmt not in ATTRIBUTE_FORMATS:
        return None
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", AttributeWarning)
        attrs = read_attributes(path, mesh)
    say(caught)
    if out is not None and fmt == "obj" and attrs.material is not None:
        check_distinct([path, *attrs.files], [out, Path(out).with_suffix(".mtl")])
    return None if attrs.empty else attrs


def carry(mesh, attrs, r, *, to_stdout: bool, fmt: str):
    """(attributes of the output or None, the report's ``attributes`` part or None)."""
    from meshfix.attributes import carry_attributes

    if attrs is None:
        return None, None
    out, report = carry_attributes(mesh, attrs, r)
    if to_stdout and fmt == "obj" and out.material is not None:
        out = out.with_dropped("material", "an OBJ on stdout has no .mtl file beside it", warn=False)
        report["dropped"] = [*report["dropped"], out.dropped[-1]]
    if report["dropped"]:
        names = ", ".join(d["attribute"] for d in report["dropped"])
        reasons = "; ".join(sorted({d["reason"] for d in report["dropped"]}))
        stderr.print(f"meshfix: warning: attributes not carried: {names} ({reasons})", markup=False,
                     soft_wrap=True)
    if report["fill"]["uv_unmapped"]:
        stderr.print(f"meshfix: note: {report['fill']['uv_unmapped']} fill faces have no UVs (the kept faces "
                     "around their hole span several UV charts or a seam)", markup=False, soft_wrap=True)
    return (None if out.empty else out), report


def say(caught) -> None:
    """Attribute warnings as one stderr line each; other warnings passed on as they came."""
    from meshfix.attributes import AttributeWarning

    for w in caught:
        if issubclass(w.category, AttributeWarning):
            stderr.print(f"meshfix: warning: {w.message}", markup=False, soft_wrap=True)
        else:
            warnings.showwarning(w.message, w.category, w.filename, w.lineno)

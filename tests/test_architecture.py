"""The import graph of meshfix/: data flows one way.

Walks every module's imports with ``ast`` (module-level and function-level imports alike) and
fails on an import circle or on a private name (``_name``) imported from another module.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "meshfix"


def _modules(root: Path) -> dict[str, Path]:
    mods = {}
    for p in root.rglob("*.py"):
        parts = p.relative_to(root.parent).with_suffix("").parts
        mods[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = p
    return mods


def _imports(mods: dict[str, Path]):
    """(edges, private): module -> the meshfix modules it imports; and every 'm imports _x from b'."""
    edges = {m: set() for m in mods}
    private = []
    for m, p in mods.items():
        is_pkg = p.name == "__init__.py"
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, ast.Import):
                for a in node.names:
                    if a.name in mods and a.name != m:
                        edges[m].add(a.name)
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    pkg = m.split(".") if is_pkg else m.split(".")[:-1]
                    pkg = pkg[: len(pkg) - node.level + 1]
                    base = ".".join(pkg + ([base] if base else []))
                if not base.startswith("meshfix"):
                    continue
                for a in node.names:
                    sub = f"{base}.{a.name}"
                    target = sub if sub in mods else base
                    # a package's own __init__ is imported first anyway: not an edge back up
                    if target in mods and target != m and not m.startswith(target + "."):
                        edges[m].add(target)
                    if a.name.startswith("_") and not a.name.startswith("__") and target == base != m:
                        private.append(f"{m} imports {a.name} from {base}")
    return edges, private


def _circles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan, iterative)."""
    index, low, on, stack, out = {}, {}, set(), [], []
    counter = 0
    for root in edges:
        if root in index:
            continue
        work = [(root, iter(sorted(edges[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on.add(root)
        while work:
            v, it = work[-1]
            for w in it:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(edges[w]))))
                    break
                if w in on:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on.discard(w)
                        comp.append(w)
                        if w == v:
                            break
                    if len(comp) > 1:
                        out.append(sorted(comp))
    return out


def test_the_walk_sees_a_circle_and_a_private_import(tmp_path):
    """The checker itself: a two-module circle and a private import in a made-up package are found."""
    pkg = tmp_path / "meshfix"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from meshfix.b import _secret\n")
    (pkg / "b.py").write_text("def f():\n    from meshfix import a\n")
    edges, private = _imports(_modules(pkg))
    assert _circles(edges) == [["meshfix.a", "meshfix.b"]]
    assert private == ["meshfix.a imports _secret from meshfix.b"]


@pytest.fixture(scope="module")
def graph():
    return _imports(_modules(ROOT))


def test_no_import_circle(graph):
    """No set of meshfix modules imports one another in a circle (function-level imports count)."""
    edges, _ = graph
    assert _circles(edges) == []


def test_no_private_import_from_another_module(graph):
    """No meshfix module imports a ``_private`` name from another module."""
    _, private = graph
    assert private == []


def _exported_names(init: Path) -> set[str]:
    """The names a package's ``__init__`` exports: its literal ``__all__`` and ``_EXPORTS`` keys."""
    names = set()
    for node in ast.walk(ast.parse(init.read_text())):
        if isinstance(node, ast.Assign) and len(node.targets) == 1 and isinstance(node.targets[0], ast.Name):
            target, value = node.targets[0].id, node.value
            if target == "__all__" and isinstance(value, (ast.List, ast.Tuple)):
                names |= {e.value for e in value.elts if isinstance(e, ast.Constant)}
            elif target == "_EXPORTS" and isinstance(value, ast.Dict):
                names |= {k.value for k in value.keys if isinstance(k, ast.Constant)}
    return names


def test_no_module_is_shadowed_by_an_exported_name():
    """No package exports a name that is also one of its submodules (the function would hide the module,
    the trap ``meshfix.trace.render`` was)."""
    clashes = []
    for init in ROOT.rglob("__init__.py"):
        subs = {p.stem for p in init.parent.glob("*.py")} | {p.name for p in init.parent.iterdir() if p.is_dir()}
        clashes += [f"{init.parent.name}.{n}" for n in sorted(_exported_names(init) & subs)]
    assert clashes == []

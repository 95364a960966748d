"""Layers one way: no import circle inside drillctl, and the store knows no study.

The import graph is built from the sources' syntax trees (nothing is imported): every
``import`` and ``from ... import`` of a module counts, at module level, inside a function
(a deferred import is still a dependency) and under ``if TYPE_CHECKING:`` (a circle for
type hints is a circle all the same).  ``from package import name`` depends on the module
``package.name`` when there is one, else on the package.  The graph's strongly connected
components must all be single modules; and no module of ``drillctl.store`` may reach the
layers above it: the study layer, the spec reader, the simulator, the report or the CLI.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "drillctl"

#: What the store (the database) must not import: every layer that uses it.
ABOVE_THE_STORE = ("drillctl.study", "drillctl.spec", "drillctl.simulate", "drillctl.report",
                   "drillctl.cli", "drillctl.reproduce", "drillctl.kernels.lfm",
                   "drillctl.stability")


def modules(root: Path, package: str) -> dict[str, Path]:
    """Dotted module name -> source file, for every module of a package directory."""
    out = {}
    for path in sorted(root.rglob("*.py")):
        parts = (package, *path.relative_to(root).with_suffix("").parts)
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = path
    return out


def _targets(module: str, is_package: bool, node: ast.Import | ast.ImportFrom,
             known: dict[str, Path]) -> list[str]:
    if isinstance(node, ast.Import):
        return [a.name for a in node.names]
    base = module if is_package else module.rpartition(".")[0]
    if node.level:
        parts = base.split(".")
        base = ".".join(parts[: len(parts) - node.level + 1])
        target = f"{base}.{node.module}" if node.module else base
    else:
        target = node.module or ""
    subs = [f"{target}.{a.name}" for a in node.names if f"{target}.{a.name}" in known]
    return subs if len(subs) == len(node.names) else [target, *subs]


def import_graph(root: Path, package: str) -> dict[str, set[str]]:
    """Module -> the modules of the package it imports (anywhere in its source)."""
    known = modules(root, package)
    graph: dict[str, set[str]] = {}
    for name, path in known.items():
        deps: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not isinstance(node, ast.Import | ast.ImportFrom):
                continue
            for target in _targets(name, path.name == "__init__.py", node, known):
                while target and target not in known:  # a name inside a module
                    target = target.rpartition(".")[0]
                if target and target != name:
                    deps.add(target)
        graph[name] = deps
    return graph


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def _edges_within(graph: dict[str, set[str]], comp: list[str]) -> str:
    return "; ".join(f"{m} -> {', '.join(sorted(graph[m] & set(comp)))}" for m in comp)


GRAPH = import_graph(PACKAGE, "drillctl")


def test_drillctl_has_no_import_circle():
    found = circles(GRAPH)
    assert not found, "import circles: " + " | ".join(_edges_within(GRAPH, c) for c in found)


@pytest.mark.parametrize("module", sorted(m for m in GRAPH if m.startswith("drillctl.store")))
def test_a_store_module_imports_no_layer_above_it(module):
    above = sorted(d for d in GRAPH[module]
                   if any(d == a or d.startswith(a + ".") for a in ABOVE_THE_STORE))
    assert not above, f"{module} imports {', '.join(above)}"


def _write(root: Path, files: dict[str, str]) -> Path:
    for rel, text in files.items():
        path = root / "pkg" / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return root / "pkg"


@pytest.mark.parametrize(("files", "expected"), [
    ({"__init__.py": "", "a.py": "from . import b\n", "b.py": "import pkg.a\n"},
     [["pkg.a", "pkg.b"]]),
    ({"__init__.py": "", "a.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n"
      "    from .b import B\n", "b.py": "def f():\n    from .a import A\n"},
     [["pkg.a", "pkg.b"]]),
    ({"__init__.py": "", "sub/__init__.py": "from .x import X\n", "sub/x.py": "X = 1\n",
      "sub/y.py": "from . import x\n"}, []),
    ({"__init__.py": "", "a.py": "from .sub import y\n", "sub/__init__.py": "",
      "sub/y.py": "from ..a import f\n"}, [["pkg.a", "pkg.sub.y"]]),
], ids=["module-level", "type-only-and-deferred", "package-init-is-no-circle",
        "relative-two-levels"])
def test_the_graph_finds_a_circle_where_there_is_one(tmp_path, files, expected):
    """The checker itself, on made-up packages: a circle through module-level, type-only
    or deferred imports is found; importing a sibling through its package is none."""
    root = _write(tmp_path, files)
    assert circles(import_graph(root, "pkg")) == expected


def private_members(root: Path) -> set[str]:
    """The private names (``_x``, not dunders) the classes of some modules define: methods
    and class attributes in their bodies, and ``self._x = ...`` in their methods."""
    names: set[str] = set()
    for path in sorted(root.rglob("*.py")):
        for cls in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not isinstance(cls, ast.ClassDef):
                continue
            for node in ast.walk(cls):
                if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                    names.add(node.name)
                elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
                    names.add(node.id)
                elif (isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store)
                      and isinstance(node.value, ast.Name) and node.value.id == "self"):
                    names.add(node.attr)
    return {n for n in names if n.startswith("_") and not n.startswith("__")}


def private_uses(path: Path, private: set[str]) -> list[str]:
    """``obj._x`` in a module, for ``_x`` in ``private`` and ``obj`` other than self/cls,
    and imports of private names from drillctl.store."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if (isinstance(node, ast.Attribute) and node.attr in private
                and not (isinstance(node.value, ast.Name) and node.value.id in ("self", "cls"))):
            found.append(f"{path.name}:{node.lineno} {ast.unparse(node)}")
        elif (isinstance(node, ast.ImportFrom) and "store" in (node.module or "").split(".")
              and any(a.name.startswith("_") for a in node.names)):
            found.append(f"{path.name}:{node.lineno} from {node.module} import "
                         + ", ".join(a.name for a in node.names))
    return found


STORE_PRIVATE = private_members(PACKAGE / "store")
MODULES = modules(PACKAGE, "drillctl")


@pytest.mark.parametrize("module", sorted(m for m in GRAPH if not m.startswith("drillctl.store")))
def test_callers_use_the_stores_public_interface(module):
    """No module above the store reaches into a store object's private members (a
    database's directories, its quarantine list, its checks) or imports a private name."""
    assert not private_uses(MODULES[module], STORE_PRIVATE)


def test_the_private_use_check_finds_one(tmp_path):
    root = _write(tmp_path, {"store/db.py": "class D:\n    def _dir(self):\n        pass\n"
                             "    def __init__(self):\n        self._moved = []\n",
                             "cli.py": "def f(db):\n    db._dir()\n    db._moved += [1]\n"
                             "    from .store.db import _helper\n"})
    private = private_members(root / "store")
    assert {"_dir", "_moved"} <= private
    assert len(private_uses(root / "cli.py", private)) == 3

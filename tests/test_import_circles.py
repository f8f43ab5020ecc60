"""The package's import structure has no circles (an AST walk, like the private-import
checks of tests/test_api.py), and the check can fail."""

from __future__ import annotations

import ast
import pathlib

import tsplines


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or \
        (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _imports(node: ast.AST, lazy: bool, type_checking: bool):
    """The import statements that run when the module is imported: module level and in
    compound statements and class bodies; unless ``type_checking``, not under
    ``if TYPE_CHECKING:`` (its ``else`` runs), and unless ``lazy``, not inside functions."""
    for child in ast.iter_child_nodes(node):
        if isinstance(child, (ast.Import, ast.ImportFrom)):
            yield child
        elif isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)) and not lazy:
            continue
        elif isinstance(child, ast.If) and _is_type_checking(child.test) and not type_checking:
            for stmt in child.orelse:
                yield from _imports(ast.Module(body=[stmt], type_ignores=[]), lazy, type_checking)
        else:
            yield from _imports(child, lazy, type_checking)


def _import_graph(root: pathlib.Path | None = None, *, lazy: bool = False,
                  type_checking: bool = False) -> dict[str, set]:
    """``{module: modules it imports}`` within the package at ``root`` (default: tsplines).

    ``import a.b`` and ``from a.b import c`` import ``a``, ``a.b`` and, when it is a
    submodule, ``a.b.c``. Edges to the module's own enclosing packages are left out:
    Python runs a package before its submodules, so a submodule taking names from its
    package (a format module calling ``from . import register_format``) closes no circle.
    """
    root = pathlib.Path(tsplines.__file__).parent if root is None else root
    modules = {}
    for path in sorted(root.rglob("*.py")):
        parts = list(path.relative_to(root.parent).with_suffix("").parts)
        is_package = parts[-1] == "__init__"
        if is_package:
            parts = parts[:-1]
        modules[".".join(parts)] = (path, is_package)
    graph: dict[str, set] = {name: set() for name in modules}
    for name, (path, is_package) in modules.items():
        package = name.split(".") if is_package else name.split(".")[:-1]
        enclosing = {".".join(package[:k]) for k in range(1, len(package) + 1)}
        targets = []
        for node in _imports(ast.parse(path.read_text(), str(path)), lazy, type_checking):
            if isinstance(node, ast.Import):
                targets += [alias.name for alias in node.names]
                continue
            base = package[:len(package) - node.level + 1] if node.level else []
            module = ".".join(base + ([node.module] if node.module else []))
            targets.append(module)
            targets += [f"{module}.{alias.name}" for alias in node.names]
        for target in targets:
            parts = target.split(".")
            for k in range(1, len(parts) + 1):
                prefix = ".".join(parts[:k])
                if prefix in modules and prefix != name and prefix not in enclosing:
                    graph[name].add(prefix)
    return graph


def _circles(graph: dict[str, set]) -> list[list[str]]:
    """The strongly connected components of more than one module, sorted (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set = set()
    found = []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(found)


def test_the_import_graph_is_read():
    """The walk sees the package's real imports (so "no circle" is not an empty graph)."""
    graph = _import_graph()
    assert "tsplines.tmesh" in graph["tsplines.surface"]
    assert "tsplines.anchor" in graph["tsplines.hints"]
    assert graph["tsplines.atomic"] == {"tsplines.errors"}  # the low module of atomic writes
    assert "tsplines.io" not in graph["tsplines.export.mesh_formats"]
    assert {"tsplines.io.json_format", "tsplines.io.samples"} <= graph["tsplines.io"]
    assert "tsplines.export.rhino" in _import_graph(lazy=True)["tsplines.io.samples"]


def test_module_level_imports_have_no_circle():
    """Importing any module of the package never meets a half-initialised module of a
    circle: the imports that run at import time (not those inside functions, nor those
    under ``if TYPE_CHECKING:``) form no circle."""
    assert _circles(_import_graph()) == []


def test_with_lazy_and_type_checking_imports_there_is_no_circle_either():
    """Counting the imports inside functions and under ``if TYPE_CHECKING:`` too (the
    structure ``farm-studio look`` draws), there is no circle either. (Before the atomic
    writer moved to ``tsplines.atomic``, ``Anchor`` to ``tsplines.anchor`` and the public
    ``remove_many`` to ``tsplines.simultaneous``, this way of counting found io/export,
    hints/surface/tmesh and knot_lines/removal.)"""
    graph = _import_graph(lazy=True, type_checking=True)
    assert _circles(graph) == []
    # the group removal sits above both of the modules it chooses between
    assert {"tsplines.knot_lines", "tsplines.removal"} <= graph["tsplines.simultaneous"]
    assert "tsplines.knot_lines" not in graph["tsplines.removal"]


def test_the_circle_check_can_fail(tmp_path):
    """The check finds a circle of three modules (relative, absolute and ``from . import``
    forms) and passes over a submodule taking names from its own package and, unless
    asked to count them, a TYPE_CHECKING import and an import inside a function."""
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    files = {
        "__init__.py": "X = 1\nfrom . import reg\n",
        "reg.py": "from . import X\n",
        "a.py": "from .b import f\n",
        "b.py": "try:\n    import pkg.c\nexcept ImportError:\n    pass\n\ndef f():\n    pass\n",
        "c.py": "from . import a\n",
        "d.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .e import E\n"
                "else:\n    E = None\n",
        "e.py": "from .d import E\n",
        "f.py": "def g():\n    from .h import y\n    return y\n",
        "h.py": "from .f import g\ny = 1\n",
    }
    for name, text in files.items():
        (pkg / name).write_text(text)
    graph = _import_graph(pkg)
    assert graph["pkg.reg"] == set() and graph["pkg"] == {"pkg.reg"}
    assert _circles(graph) == [["pkg.a", "pkg.b", "pkg.c"]]
    assert _circles(_import_graph(pkg, lazy=True)) == [["pkg.a", "pkg.b", "pkg.c"],
                                                       ["pkg.f", "pkg.h"]]
    assert _circles(_import_graph(pkg, type_checking=True)) == [["pkg.a", "pkg.b", "pkg.c"],
                                                                ["pkg.d", "pkg.e"]]

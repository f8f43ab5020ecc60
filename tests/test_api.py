"""The public API holds no surprises (issue 13): results are immutable values (== by value,
hash consistent with it, arrays read-only), one meaning per name, s/t everywhere."""

import copy
import pickle
from fractions import Fraction as F

import numpy as np
import pytest

import tsplines
from tsplines.testing import random_tspline
from tsplines.values import same_value, value_key

import removal_cases as rc


def _fig4_surface(seed=4):
    with_pr, without_pr = rc.fig4_meshes()
    n = len(without_pr.anchor_indices)
    base = tsplines.TSpline(without_pr, np.random.default_rng(seed).normal(size=(n, 3)))
    return tsplines.insert(base, rc.FIG4_S[7], rc.FIG4_T[7]).surface


def test_surface_equality_is_by_value():
    a = random_tspline(6, 6, 3, seed=3, removals=3, rational=True)
    b = tsplines.TSpline(a.tmesh, np.array(a.control_points), np.array(a.weights))
    assert a == b and a is not b and hash(a) == hash(b)
    moved = tsplines.TSpline(a.tmesh, a.control_points + 1e-9, a.weights)
    assert a != moved
    reweighted = tsplines.TSpline(a.tmesh, a.control_points, a.weights * 2)
    assert a != reweighted
    assert a != random_tspline(6, 6, 3, seed=4, removals=3)
    assert pickle.loads(pickle.dumps(a)) == a
    assert (a == "a surface") is False


@pytest.mark.parametrize("removable", [True, False])
def test_removal_compares_and_hashes_by_value(removable):
    surf = _fig4_surface()
    if removable:  # the inserted point goes again exactly
        anchor = surf.anchor_at(rc.FIG4_S[7], rc.FIG4_T[7])
    else:  # an original point carrying a free control point
        anchor = surf.anchors[len(surf) // 2]
    r1 = tsplines.remove(surf, anchor)
    r2 = tsplines.remove(surf, anchor)
    assert r1.removable is removable
    assert r1 == r2 and hash(r1) == hash(r2)
    assert len({r1, r2}) == 1
    back = pickle.loads(pickle.dumps(r1))
    assert back == r1 and hash(back) == hash(r1)
    assert not back.residue.flags.writeable
    # another anchor, or the same anchor of a surface with other points: not equal
    other = surf.anchors[len(surf) // 2 + 7]
    assert other != anchor and tsplines.remove(surf, other) != r1
    moved = tsplines.TSpline(surf.tmesh, surf.control_points * 2.0)
    assert tsplines.remove(moved, anchor) != r1


def test_removal_residue_is_read_only():
    surf = _fig4_surface()
    res = tsplines.remove(surf, surf.anchors[len(surf) // 2])
    assert not res.removable and np.linalg.norm(res.residue) > 0
    with pytest.raises(ValueError, match="read-only"):
        res.residue[0] = 0.0
    for term in res.residue_terms:
        with pytest.raises(ValueError, match="read-only"):
            term.value[0] = 0.0
    # a term is a value too: equal to a copy, hashable
    term = res.residue_terms[0]
    twin = copy.deepcopy(term)
    assert twin == term and hash(twin) == hash(term)


def test_insertion_compares_and_hashes_by_value():
    knots = [0, 0, 0, 0, 1, 2, 3, 4, 4, 4, 4]
    cp = np.random.default_rng(2).normal(size=(7, 7, 3))
    surf = tsplines.TSpline.from_bspline(knots, knots, cp)
    i1, i2 = tsplines.insert(surf, 2, F(3, 2)), tsplines.insert(surf, 2, F(3, 2))
    assert i1 == i2 and hash(i1) == hash(i2) and len({i1, i2}) == 1
    assert i1 != tsplines.insert(surf, 2, F(5, 2))
    line = tsplines.insert_knot_line(surf, s=F(1, 3))
    assert line == tsplines.insert_knot_line(surf, s=F(1, 3))
    assert line != tsplines.insert_knot_line(surf, s=F(1, 4))


def test_value_helpers_agree_on_signed_zero_and_nesting():
    a = (np.array([0.0, 1.0]), {1: F(1, 2)}, [np.zeros(2)])
    b = (np.array([-0.0, 1.0]), {1: F(1, 2)}, [np.zeros(2)])
    assert same_value(a, b) and hash(value_key(a)) == hash(value_key(b))
    assert not same_value(a, (np.array([0.0, 1.0, 2.0]), {1: F(1, 2)}, [np.zeros(2)]))
    assert not same_value(np.zeros(2), (0.0, 0.0))
    assert not same_value((1, 2), [1, 2])


def test_one_meaning_per_anchors_name():
    """``TSpline.anchors`` is the tuple of Anchor; the mesh's index array is
    ``TMesh.anchor_indices`` (the old name warns and gives the same array)."""
    surf = random_tspline(6, 6, 3, seed=5, removals=2)
    mesh = surf.tmesh
    idx = mesh.anchor_indices
    assert idx.shape == (len(surf), 2) and not idx.flags.writeable
    assert [a.index for a in surf.anchors] == [tuple(p) for p in idx.tolist()]
    assert all(isinstance(a, tsplines.Anchor) for a in surf.anchors)
    with pytest.warns(DeprecationWarning, match="anchor_indices"):
        old = mesh.anchors
    assert old is idx


def test_from_bspline_says_s_and_t():
    knots = [0, 0, 0, 0, 1, 2, 2, 2, 2]
    cp = np.random.default_rng(0).random((5, 5, 3))
    a = tsplines.TSpline.from_bspline(knots_s=knots, knots_t=knots, control_points=cp)
    with pytest.warns(DeprecationWarning) as got:
        b = tsplines.TSpline.from_bspline(knots_u=knots, knots_v=knots, control_points=cp)
    assert sorted(str(w.message) for w in got) == [
        "from_bspline: the keyword knots_u is renamed knots_s",
        "from_bspline: the keyword knots_v is renamed knots_t"]
    assert a == b
    with pytest.raises(tsplines.ParameterError, match="knots_s or knots_u"):
        tsplines.TSpline.from_bspline(knots, knots_t=knots, knots_u=knots, control_points=cp)
    with pytest.raises(tsplines.KnotError, match="knots_t is not clamped"):
        tsplines.TSpline.from_bspline(knots, [0, 1, 1, 1, 1, 2, 2, 2, 2], cp)


def test_the_simplification_module_is_not_shadowed():
    """``tsplines.simplify`` is the function; its module is ``tsplines.simplification``."""
    import importlib
    module = importlib.import_module("tsplines.simplification")
    assert tsplines.simplify is module.simplify and callable(tsplines.simplify)
    assert tsplines.Simplification is module.Simplification
    with pytest.raises(ModuleNotFoundError):
        importlib.import_module("tsplines.simplify")


def _private_imports():
    """``(module file, line, name)`` of every ``from X import _name`` in the package where
    ``_name`` is not a submodule of X (a package may import its own private modules)."""
    import ast
    import pathlib
    root = pathlib.Path(tsplines.__file__).parent
    found = []
    for path in sorted(root.rglob("*.py")):
        rel = path.relative_to(root.parent)
        package = list(rel.parent.parts)
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if not isinstance(node, ast.ImportFrom) or node.module == "__future__":
                continue
            base = package[:len(package) - node.level + 1] if node.level else []
            target = root.parent.joinpath(*base, *(node.module or "").split("."))
            for alias in node.names:
                if not alias.name.startswith("_") or alias.name.endswith("__"):
                    continue
                if (target / f"{alias.name}.py").exists() or (target / alias.name).is_dir():
                    continue  # a private submodule of the importing package
                found.append((str(rel), node.lineno, alias.name))
    return found


def test_no_module_imports_another_modules_private_names():
    """Modules talk through named (internal) interfaces, e.g. simplification through
    ``tsplines.removal_steps``, never through ``_private`` names."""
    assert _private_imports() == []


def test_simplification_reaches_removal_through_its_steps_module():
    """``tsplines.simplification`` takes removal's internals from ``tsplines.removal_steps``
    (the steps module), and from ``tsplines.removal`` only public API."""
    import ast
    import pathlib
    path = pathlib.Path(tsplines.__file__).parent / "simplification.py"
    from_removal, from_steps = set(), set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.level == 1:
            names = {a.name for a in node.names}
            if node.module == "removal":
                from_removal |= names
            elif node.module == "removal_steps":
                from_steps |= names
    assert from_steps and from_removal <= set(tsplines.__all__), from_removal
    import tsplines.removal_steps as steps
    assert from_steps <= set(steps.__all__)
    assert all(getattr(steps, name) is not None for name in steps.__all__)


def test_the_private_import_check_can_fail(tmp_path, monkeypatch):
    """The check above sees a private import (an AST walk, not a text search)."""
    import pathlib
    pkg = tmp_path / "tsplines"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from .b import (public,\n    _hidden)\nfrom . import _sub\n")
    (pkg / "_sub.py").write_text("")
    monkeypatch.setattr(tsplines, "__file__", str(pkg / "__init__.py"))
    assert _private_imports() == [(str(pathlib.Path("tsplines", "a.py")), 1, "_hidden")]



def _private_uses(root=None):
    """``(file, line, name)`` of every ``x._name`` in the package whose module defines
    no ``_name`` itself (a function, class, assignment, attribute, argument or slot), and
    whose receiver is not ``self``/``cls`` (a subclass may use its base's)."""
    import ast
    import pathlib
    root = pathlib.Path(tsplines.__file__).parent if root is None else root
    found = []
    for path in sorted(root.rglob("*.py")):
        tree = ast.parse(path.read_text(), str(path))
        own = set()
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                own.add(node.name)
            elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
                own.add(node.id)
            elif isinstance(node, ast.Attribute) and isinstance(node.ctx, (ast.Store, ast.Del)):
                own.add(node.attr)
            elif isinstance(node, ast.arg):
                own.add(node.arg)
            elif isinstance(node, ast.Constant) and isinstance(node.value, str):
                own.add(node.value)  # __slots__, getattr and __dict__ keys
        for node in ast.walk(tree):
            if not isinstance(node, ast.Attribute) or not node.attr.startswith("_") \
                    or node.attr.endswith("__") or node.attr in own \
                    or node.attr in ("_asdict", "_replace", "_fields", "_make"):
                continue
            if isinstance(node.value, ast.Name) and node.value.id in ("self", "cls"):
                continue
            found.append((str(path.relative_to(root.parent)), node.lineno, node.attr))
    return found


def test_no_module_uses_another_modules_private_attributes():
    """Nor through attributes: ``TSpline._trusted`` from simplification, say, goes
    through ``tsplines.surface.trusted_surface`` (each module's docstring lists its
    internal interface)."""
    assert _private_uses() == []


def test_the_private_attribute_check_can_fail(tmp_path):
    """The check above sees a foreign underscore attribute and passes over a module's
    own ones and ``self``'s."""
    import pathlib
    pkg = tmp_path / "tsplines"
    pkg.mkdir()
    (pkg / "a.py").write_text("from .b import Thing\n\ndef f(x):\n    return Thing._fast(x)\n")
    (pkg / "b.py").write_text("class Thing:\n    def _fast(self, x):\n        return x\n\n"
                              "    def g(self):\n        return self._fast(1), self._base()\n")
    assert _private_uses(pkg) == [(str(pathlib.Path("tsplines", "a.py")), 4, "_fast")]

def _public_callables():
    """``(name, function)`` of every function in ``tsplines.__all__`` and every public
    method, property and cached property of its classes (errors aside)."""
    import functools
    import inspect
    out = []
    for name in tsplines.__all__:
        obj = getattr(tsplines, name)
        if inspect.isfunction(obj):
            out.append((name, obj))
        elif inspect.isclass(obj) and not issubclass(obj, BaseException):
            for key, member in vars(obj).items():
                if key.startswith("_") and key != "__init__":
                    continue
                func = getattr(member, "__func__", None) or getattr(member, "fget", None) \
                    or getattr(member, "func", None) or getattr(member, "build", None) or member
                if isinstance(member, functools.cached_property):
                    func = member.func
                if inspect.isfunction(func):
                    out.append((f"{name}.{key}", func))
    return out


def test_the_public_api_is_annotated():
    """Type hints on every parameter and return of the public API (mypy checks them:
    ``[tool.mypy]`` in pyproject.toml, run by ``make test``)."""
    import inspect
    missing = []
    for name, func in _public_callables():
        sig = inspect.signature(inspect.unwrap(func))
        for p in list(sig.parameters.values())[1 if "." in name else 0:]:
            if p.annotation is inspect.Parameter.empty:
                missing.append(f"{name}({p.name})")
        if sig.return_annotation is inspect.Signature.empty and not name.endswith("__init__"):
            missing.append(f"{name} -> ?")
    assert len(_public_callables()) > 60
    assert missing == []


def test_every_result_is_a_hashable_value():
    """Simplification, Fit, Refit and DeviationBound too: equal to a copy (arrays by
    value), with the copy's hash."""
    knots = [0, 0, 0, 0, 1, 2, 3, 3, 3, 3]
    cp = np.random.default_rng(1).normal(size=(6, 6, 3))
    surf = tsplines.TSpline.from_bspline(knots, knots, cp)
    ins = tsplines.insert(surf, 1, F(1, 2))
    x = np.linspace(0, 1, 6)
    fitted = tsplines.fit(x, x, np.add.outer(x, x) ** 2, tol=1e-2)
    results = [tsplines.simplify(ins.surface), fitted,
               tsplines.refit(fitted.full_surface, fitted.reference),
               tsplines.deviation_bound(surf, ins.surface), ins,
               tsplines.remove(ins.surface, ins.inserted[0])]
    for res in results:
        twin = copy.deepcopy(res)
        assert twin == res and hash(twin) == hash(res), type(res).__name__

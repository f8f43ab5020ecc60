"""Value semantics for the result classes: frozen dataclasses whose fields may hold arrays.

``==`` compares the fields marked ``compare=True`` by value (arrays with
:func:`numpy.array_equal`, also inside tuples, lists and dicts) and ``hash`` agrees
with it: an array hashes by its shape and its entries as Python numbers, so ``0.0``
and ``-0.0`` (equal) hash alike. Internal: used by :mod:`tsplines.removal` and
:mod:`tsplines.refinement`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any, Callable, Iterator, TypeVar

import numpy as np

C = TypeVar("C", bound=type)


def frozen_array(value: Any, *, dtype: Any = np.float64) -> np.ndarray:
    """A read-only copy of ``value`` as an array (a result must not be writable)."""
    out = np.array(value, dtype=dtype)
    out.flags.writeable = False
    return out


class FrozenMapping(Mapping):
    """A read-only mapping (a copy of the one given) with ``==`` and ``hash`` by value;
    equal to any mapping with the same items (a ``dict`` included)."""

    __slots__ = ("_d", "_hash")
    _d: dict
    _hash: int | None

    def __init__(self, items: Any = ()) -> None:
        object.__setattr__(self, "_d", dict(items))
        object.__setattr__(self, "_hash", None)

    def __getitem__(self, key: Any) -> Any:
        return self._d[key]

    def __iter__(self) -> Iterator[Any]:
        return iter(self._d)

    def __len__(self) -> int:
        return len(self._d)

    def __contains__(self, key: Any) -> bool:
        return key in self._d

    def __eq__(self, other: Any) -> bool:
        if isinstance(other, FrozenMapping):
            return self._d == other._d
        if isinstance(other, Mapping):
            return self._d == dict(other.items())
        return NotImplemented

    def __hash__(self) -> int:
        if self._hash is None:
            object.__setattr__(self, "_hash", hash(frozenset(self._d.items())))
        return self._hash  # type: ignore[return-value]

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"{type(self).__name__} is read-only")

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self._d!r})"

    def __reduce__(self) -> tuple:
        return (type(self), (self._d,))


def same_value(a: Any, b: Any) -> bool:
    """``a == b`` by value, arrays included (at any depth of tuples, lists and dicts)."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return (isinstance(a, np.ndarray) and isinstance(b, np.ndarray)
                and a.shape == b.shape and bool(np.array_equal(a, b)))
    if isinstance(a, (tuple, list)) and isinstance(b, (tuple, list)):
        return (type(a) is type(b) and len(a) == len(b)
                and all(same_value(x, y) for x, y in zip(a, b)))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same_value(a[k], b[k]) for k in a)
    return bool(a == b)


def value_key(x: Any) -> Any:
    """A hashable stand-in for ``x`` that is equal for values :func:`same_value` calls equal."""
    if isinstance(x, np.ndarray):
        return ("ndarray", x.shape, tuple(x.ravel().tolist()))
    if isinstance(x, (tuple, list)):
        return (type(x).__name__, tuple(value_key(y) for y in x))
    if isinstance(x, dict):
        return ("dict", frozenset((k, value_key(v)) for k, v in x.items()))
    return x


def value_semantics(*, also: tuple[str, ...] = ()) -> Callable[[C], C]:
    """Class decorator for a frozen dataclass: ``==`` and ``hash`` by the value of its
    compared fields (see the module docstring). ``also`` names attributes (e.g. a lazily
    built surface) that ``==`` compares too but ``hash`` leaves out, which keeps the two
    consistent."""
    def decorate(cls: C) -> C:
        names = tuple(f.name for f in dataclasses.fields(cls) if f.compare)
        _install(cls, names, names + tuple(also))
        return cls
    return decorate


def _install(cls: type, hashed: tuple[str, ...], compared: tuple[str, ...]) -> None:
    def __eq__(self: Any, other: Any) -> Any:
        if other.__class__ is not self.__class__:
            return NotImplemented
        return self is other or all(same_value(getattr(self, n), getattr(other, n))
                                    for n in compared)

    def __hash__(self: Any) -> int:
        return hash((cls.__name__,) + tuple(value_key(getattr(self, n)) for n in hashed))

    cls.__eq__ = __eq__  # type: ignore[method-assign,assignment]
    cls.__hash__ = __hash__  # type: ignore[method-assign,assignment]

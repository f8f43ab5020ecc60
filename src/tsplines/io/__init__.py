"""Reading and writing T-spline files, and the examples bundled with the package.

:func:`read` and :func:`write` dispatch on the file extension to one module per format
(like meshio). A format module registers itself with :func:`register_format`, giving

* ``reader(data: bytes, source: str) -> TSpline``: parse the file's bytes; ``source``
  (the path as given) names the file in error messages;
* ``writer(surface, stream, **options)``: write to an open stream (binary or text, as the
  format declares). :func:`write` owns the file: it writes a temporary file in the target
  directory and moves it into place with :func:`os.replace` (:mod:`tsplines.atomic`), so
  a failure never leaves a partial file and never clobbers an existing one.

Formats: ``.json`` (:mod:`tsplines.io.json_format`, documented in ``docs/format.md``);
``.tsm`` (:mod:`tsplines.io.tsm`, T-Splines for Rhino, one rectangular region; ``docs/exports.md``);
``.step`` / ``.stp``, write-only (:mod:`tsplines.io.step_format`, ``docs/exports.md``).

Examples
--------
>>> import tsplines
>>> surface = tsplines.io.example("tensor_grid")
>>> surface.dim
3
"""

from __future__ import annotations

import importlib.resources
import inspect
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from ..atomic import write_atomically
from ..errors import ReadError, WriteError
from ..surface import TSpline

__all__ = ["Format", "example", "example_names", "example_path", "formats", "read",
           "register_format", "schema", "schema_path", "write", "write_examples"]


@dataclass(frozen=True)
class Format:
    """A registered file format.

    Attributes
    ----------
    name : str
        Short name, usable as ``file_format=`` in :func:`read` and :func:`write`.
    extensions : tuple of str
        Lower-case extensions with the dot, e.g. ``(".json",)``.
    reader : callable or None
        ``reader(data: bytes, source: str) -> TSpline``; ``None`` if write-only.
    writer : callable or None
        ``writer(surface, stream, **options)``; ``None`` if read-only.
    binary : bool
        Whether ``writer`` expects a binary stream (else a UTF-8 text stream).
    """

    name: str
    extensions: tuple[str, ...]
    reader: Callable | None = None
    writer: Callable | None = None
    binary: bool = False


_FORMATS: dict[str, Format] = {}      # by name
_EXTENSIONS: dict[str, Format] = {}   # by extension


def register_format(fmt: Format) -> None:
    """Register (or replace) a file format for :func:`read` and :func:`write`."""
    _FORMATS[fmt.name] = fmt
    for ext in fmt.extensions:
        _EXTENSIONS[ext.lower()] = fmt


def formats() -> dict[str, Format]:
    """The registered formats, by name."""
    return dict(_FORMATS)


def checked_fspath(path, error) -> str:
    """``os.fspath(path)``; ``error`` (a :class:`~tsplines.TSplineError` class) when ``path``
    is no path. Internal (the format modules use it)."""
    try:
        return os.fspath(path)
    except TypeError:
        raise error(f"expected a file path, got {type(path).__name__}") from None


def _format_for(path: str, file_format, error, role: str) -> Format:
    if file_format is not None:
        fmt = _FORMATS.get(file_format)
        if fmt is None:
            raise error(f"unknown file format {file_format!r} "
                        f"(known: {', '.join(sorted(_FORMATS))})")
    else:
        ext = os.path.splitext(path)[1].lower()
        # the extensions that can be read (written), e.g. not .step for reading
        known = ", ".join(sorted(e for e, f in _EXTENSIONS.items() if getattr(f, role)))
        if not ext:
            raise error(f"{path}: no file extension to choose a format from (known: {known}); "
                        "pass file_format=")
        fmt = _EXTENSIONS.get(ext)
        if fmt is None:
            raise error(f"{path}: unknown file extension {ext!r} (known: {known})")
    if getattr(fmt, role) is None:
        raise error(f"{path}: format {fmt.name!r} cannot be "
                    f"{'read' if role == 'reader' else 'written'}")
    return fmt


def read(path: str | os.PathLike[str], *, file_format: str | None = None) -> TSpline:
    """Read a T-spline surface from a file.

    Parameters
    ----------
    path : str or os.PathLike
        The file; its extension chooses the format (``.json``, ``.tsm``).
    file_format : str, optional
        A registered format name, overriding the extension.

    Returns
    -------
    TSpline

    Raises
    ------
    ReadError
        If the file cannot be opened, the extension is unknown, or the content is not a
        valid T-spline; the message names the file and the location of the problem.
    """
    path = checked_fspath(path, ReadError)
    # a directory, or a missing file without an extension, is said before "no file
    # extension" (an unknown extension is an error whether or not the file exists)
    if os.path.isdir(path) or (file_format is None and not os.path.splitext(path)[1]):
        _check_readable(path)
    fmt = _format_for(path, file_format, ReadError, "reader")
    return fmt.reader(read_file_bytes(path), path)


def _check_readable(path: str) -> None:
    if os.path.isdir(path):
        raise ReadError(f"{path}: is a directory, not a file")
    if not os.path.exists(path):
        raise ReadError(f"{path}: no such file")


def read_file_bytes(path: str) -> bytes:
    """The bytes of the file ``path``; :class:`ReadError` naming it (no such file, a
    directory, permission denied, ...) instead of an ``OSError``."""
    _check_readable(path)
    try:
        return Path(path).read_bytes()
    except FileNotFoundError:
        raise ReadError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise ReadError(f"{path}: is a directory, not a file") from None
    except PermissionError:
        raise ReadError(f"{path}: permission denied") from None
    except OSError as exc:
        raise ReadError(f"{path}: cannot read the file: {exc.strerror or exc}") from None


def write(surface: TSpline, path: str | os.PathLike[str], *, file_format: str | None = None,
          **options: Any) -> None:
    """Write a T-spline surface to a file, atomically.

    Parameters
    ----------
    surface : TSpline
    path : str or os.PathLike
        The target; its extension chooses the format (``.json``, ``.tsm``). An existing file is
        replaced only once the new content is completely written.
    file_format : str, optional
        A registered format name, overriding the extension.
    **options
        Passed to the format's writer (JSON: ``name``, ``description``).

    Raises
    ------
    WriteError
        If the extension is unknown, the directory is missing or not writable, or writing
        fails; no partial file is left behind.
    """
    path = checked_fspath(path, WriteError)
    fmt = _format_for(path, file_format, WriteError, "writer")
    if not isinstance(surface, TSpline):
        raise WriteError(f"{path}: expected a TSpline to write, got {type(surface).__name__}")
    try:  # refuse unknown options before any file is touched
        inspect.signature(fmt.writer).bind(surface, None, **options)
    except TypeError as exc:
        raise WriteError(f"{path}: format {fmt.name!r}: {exc}") from None
    write_atomically(path, lambda stream: fmt.writer(surface, stream, **options),
                     binary=fmt.binary)


# ---------------------------------------------------------------------- bundled data
def _package_file(*parts: str):
    return importlib.resources.files("tsplines").joinpath(*parts)


def example_names() -> list[str]:
    """Names of the bundled examples (``"tensor_grid"``, ``"t_junctions"``, ...)."""
    folder = _package_file("examples")
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".json"))


def example_path(name: str) -> Path:
    """Path of a bundled example, by name with or without ``.json``.

    Raises
    ------
    ReadError
        If there is no such example.
    """
    stem = name[:-5] if name.endswith(".json") else name
    names = example_names()
    if stem not in names:
        raise ReadError(f"no bundled example named {name!r} (available: {', '.join(names)})")
    return Path(str(_package_file("examples", stem + ".json")))


def example(name: str) -> TSpline:
    """Read a bundled example (see :func:`example_names`)."""
    return read(example_path(name))


def schema_path(version: int = 1) -> Path:
    """Path of the JSON Schema (draft 2020-12) of the JSON format's ``version``."""
    p = _package_file("schema", f"tspline-{version}.schema.json")
    if not p.is_file():
        raise ReadError(f"no JSON Schema for format version {version!r}")
    return Path(str(p))


def schema(version: int = 1) -> dict:
    """The JSON Schema of the JSON format's ``version``, as a dict."""
    import json
    return json.loads(schema_path(version).read_text(encoding="utf-8"))


# format modules register themselves on import
from . import json_format, tsm  # noqa: E402,F401
from . import step_format  # noqa: E402,F401
from .samples import write_examples  # noqa: E402

"""Shared pieces of the command line tool: exit codes, errors, input, staged outputs, JSON.

Exit codes (documented in ``docs/cli.md``):

* 0 -- success;
* 1 -- the operation is not possible (point not removable, insertion refused, ...);
* 2 -- usage or bad input (missing file, unreadable JSON, invalid T-mesh, unknown format,
  missing output directory, refused overwrite, ...);
* 3 -- an output could not be written (disk full, permission denied, ...);
* 4 -- internal error (a bug: please report it);
* 130 -- interrupted (Ctrl-C; ``main``).

Outputs are *staged*: every output file is first written (by the library's own atomic
writers) to a temporary file next to its target, and all of them are moved into place
only when the command has succeeded (:class:`Staging`, on the steps of
:mod:`tsplines.atomic`). A failing command therefore
leaves no partial file and never touches an existing file, in particular not its input.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
from fractions import Fraction
from pathlib import Path

import click
import numpy as np

from ..atomic import move_into_place, temporary_path
from ..errors import InternalError, RefinementError, RemovalError, TSplineError, WriteError

EXIT_OK = 0
EXIT_NOT_POSSIBLE = 1
EXIT_USAGE = 2
EXIT_WRITE = 3
EXIT_INTERNAL = 4


class CliError(Exception):
    """An error the tool reports as one line on stderr, with an exit code."""

    def __init__(self, message: str, code: int = EXIT_USAGE):
        super().__init__(message)
        self.code = code


def exit_code_for(exc: BaseException) -> int:
    """The exit code for an exception that ends a command."""
    if isinstance(exc, CliError):
        return exc.code
    if isinstance(exc, WriteError):
        return EXIT_WRITE
    if isinstance(exc, (RefinementError, RemovalError)):
        return EXIT_NOT_POSSIBLE
    if isinstance(exc, InternalError):
        return EXIT_INTERNAL
    if isinstance(exc, TSplineError):
        return EXIT_USAGE
    if isinstance(exc, OSError):
        return EXIT_USAGE
    return EXIT_INTERNAL


def one_line(text) -> str:
    """A message squeezed onto one line."""
    parts = [p.strip() for p in str(text).splitlines() if p.strip()]
    return "; ".join(parts) if parts else type(text).__name__


# ---------------------------------------------------------------------- parsing
def parse_knot_pair(text: str, what: str = "S,T") -> tuple[Fraction, Fraction]:
    """``"s,t"`` with each a number or fraction (``"1/3"``, ``"0.25"``), exactly."""
    parts = [p.strip() for p in str(text).split(",")]
    if len(parts) != 2 or not all(parts):
        raise click.BadParameter(f"expected {what} as two numbers separated by a comma "
                                 f"(e.g. '0.5,1/3'), got {text!r}")
    out = []
    for p in parts:
        try:
            value = Fraction(p)
        except (ValueError, ZeroDivisionError):
            raise click.BadParameter(f"cannot read the number {p!r} in {text!r}") from None
        out.append(value)
    return out[0], out[1]


class _Tolerance(click.ParamType):
    """``--tol``: a finite number >= 0 (``nan``, ``inf`` and negatives are usage errors,
    exit 2, before the file is read)."""

    name = "tol"

    def convert(self, value, param, ctx):
        if isinstance(value, float):
            t = value
        else:
            try:
                t = float(str(value).strip())
            except ValueError:
                self.fail(f"expected a number, got {value!r}", param, ctx)
        if not (math.isfinite(t) and t >= 0):
            self.fail(f"expected a finite number >= 0, got {value!r}", param, ctx)
        return t


TOLERANCE = _Tolerance()


def parse_index_pair(text: str) -> tuple[int, int]:
    """``"i,j"`` with two integers."""
    parts = [p.strip() for p in str(text).split(",")]
    try:
        if len(parts) != 2:
            raise ValueError
        return int(parts[0]), int(parts[1])
    except ValueError:
        raise click.BadParameter(f"expected an index pair I,J of two integers (e.g. '5,4'), "
                                 f"got {text!r}") from None


def parse_size(text: str) -> tuple[int, int]:
    """``"WxH"`` in pixels."""
    parts = str(text).lower().replace("*", "x").split("x")
    try:
        if len(parts) != 2:
            raise ValueError
        w, h = int(parts[0]), int(parts[1])
    except ValueError:
        raise click.BadParameter(f"expected WIDTHxHEIGHT in pixels (e.g. 800x600), got "
                                 f"{text!r}") from None
    if not (50 <= w <= 20000 and 50 <= h <= 20000):
        raise click.BadParameter(f"width and height must be between 50 and 20000 pixels, got "
                                 f"{text!r}")
    return w, h


# ---------------------------------------------------------------------- input
class Document:
    """An input surface with the name and description of its JSON document."""

    def __init__(self, path: str, surface, name=None, description=None):
        self.path = path
        self.surface = surface
        self.name = name
        self.description = description

    def write_options(self) -> dict:
        opts = {}
        if self.name is not None:
            opts["name"] = self.name
        if self.description is not None:
            opts["description"] = self.description
        return opts


def load(path: str) -> Document:
    """Read a T-spline file (``.json``); :class:`ReadError` (exit 2) on any problem."""
    from ..io import formats
    ext = Path(path).suffix.lower()
    if ext == ".3dm":
        raise CliError(f"{path}: a Rhino file holds NURBS surfaces, not a T-spline; import it "
                       f"first with: tsplines convert {path} OUT.json")
    if os.path.isdir(path):
        raise CliError(f"{path}: is a directory, not a file")
    if not os.path.exists(path):
        raise CliError(f"{path}: no such file")
    if ext == ".json":
        from ..io.json_format import read_document
        doc = read_document(path)
        return Document(path, doc.surface, doc.name, doc.description)
    known = sorted(ext for f in formats().values() if f.reader for ext in f.extensions)
    if ext not in known:
        raise CliError(f"{path}: unknown input format {ext or '(no extension)'!r} "
                       f"(known: {', '.join(known)})")
    from ..io import read
    return Document(path, read(path))


def invalid_mesh_defects(exc: BaseException):
    """The :class:`~tsplines.tmesh.Defect` list behind a read error, if any."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        defects = getattr(exc, "defects", None)
        if defects:
            return list(defects)
        exc = exc.__cause__ or exc.__context__
    return []


# ---------------------------------------------------------------------- outputs
def check_output(path: str, *, extensions, inputs=(), force: bool = False,
                 in_place: bool = False, what: str = "output") -> str:
    """Validate an output path before any work is done (exit 2 on a problem; exit 3
    when its directory is not writable).

    ``extensions`` maps lower-case extensions (with the dot) to a description. The
    output may not be an input file unless ``in_place`` or ``force``, and may not be an
    existing file unless ``force`` (or ``in_place`` for the input itself).
    """
    path = os.fspath(path)
    if not path:
        raise CliError(f"the {what} path is empty")
    ext = Path(path).suffix.lower()
    if ext not in extensions:
        known = ", ".join(sorted(extensions))
        raise CliError(f"{path}: unknown {what} format {ext or '(no extension)'!r} "
                       f"(this command writes: {known})")
    if os.path.isdir(path):
        raise CliError(f"{path}: is a directory; give a file name")
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        if os.path.exists(folder):
            raise CliError(f"cannot write {path}: {folder} is not a directory")
        raise CliError(f"cannot write {path}: directory {folder} does not exist")
    _check_writable(path, folder)
    if os.path.exists(path):
        is_input = any(_same_file(path, p) for p in inputs)
        if is_input and not (force or in_place):
            raise CliError(f"refusing to overwrite the input file {path}; pass --in-place "
                           "(or --force) to replace it")
        if not is_input and not force:
            raise CliError(f"{path} exists; pass --force to overwrite it")
    return path


def _check_writable(path: str, folder: str) -> None:
    """Create and remove a temporary file in ``folder``, as the staged output will
    (exit 3 when that fails: permission denied, read-only file system, ...). Trying is
    the only reliable test: ``os.access`` is wrong for root and on some file systems."""
    try:
        fd, probe = tempfile.mkstemp(prefix=f".{os.path.basename(path)}.", suffix=".probe",
                                     dir=folder)
    except OSError as exc:
        raise CliError(f"cannot write {path}: {exc.strerror or exc} in directory {folder}",
                       EXIT_WRITE) from None
    os.close(fd)
    with contextlib.suppress(OSError):
        os.remove(probe)


def _same_file(a: str, b: str) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.abspath(a) == os.path.abspath(b)


# the targets moved into place during this run, in order (set by ``main`` for its
# Ctrl-C message: an output already in place is complete, the others were not written)
WRITTEN: list = []


class Staging:
    """Temporary files next to their targets, moved into place together by :meth:`commit`.

    Use as a context manager: on a clean exit the staged files replace their targets;
    on any exception every temporary file is removed and the targets stay untouched.
    An interrupt (Ctrl-C) between two moves leaves the first target complete and in
    place (each move is one atomic rename) and removes the remaining temporary files.
    """

    def __init__(self):
        self._items: list[tuple[str, str]] = []

    def path(self, target: str) -> str:
        """A fresh temporary path in ``target``'s directory with ``target``'s extension."""
        target = os.fspath(target)
        try:
            tmp = temporary_path(target, suffix=f".tmp{Path(target).suffix}")
        except WriteError as exc:
            raise CliError(str(exc), EXIT_WRITE) from None
        self._items.append((tmp, target))
        return tmp

    def commit(self) -> None:
        for k, (tmp, target) in enumerate(self._items):
            try:
                if not os.path.isfile(tmp) or (os.path.getsize(tmp) == 0):
                    raise CliError(f"cannot write {target}: the writer produced no data",
                                   EXIT_WRITE)
                move_into_place(tmp, target)
            except WriteError as exc:
                raise CliError(str(exc), EXIT_WRITE) from None
            except OSError as exc:
                raise CliError(f"cannot write {target}: {exc.strerror or exc}",
                               EXIT_WRITE) from None
            self._items[k] = (None, target)
            WRITTEN.append(target)

    def discard(self) -> None:
        for tmp, _ in self._items:
            if tmp is not None:
                with contextlib.suppress(OSError):
                    os.remove(tmp)
        self._items = []

    def __enter__(self) -> "Staging":
        return self

    def __exit__(self, exc_type, exc, tb) -> bool:
        try:
            if exc_type is None:
                self.commit()
        finally:
            self.discard()
        return False


@contextlib.contextmanager
def writing(target: str, tmp: str | None = None):
    """Turn a failure while writing ``target`` (through its staged ``tmp``) into a
    one-line write failure (exit 3) that names ``target``."""
    try:
        yield
    except WriteError as exc:
        message = str(exc)
        if tmp is not None:
            message = message.replace(os.path.abspath(tmp), target).replace(tmp, target)
        raise CliError(one_line(message), EXIT_WRITE) from None
    except OSError as exc:
        raise CliError(f"cannot write {target}: {exc.strerror or exc}", EXIT_WRITE) from None


def write_surface(staging: Staging, surface, target: str, **options) -> None:
    """Write a surface as JSON to ``target`` through ``staging``."""
    from ..io import write
    tmp = staging.path(target)
    with writing(target, tmp):
        write(surface, tmp, file_format="json", **options)


# ---------------------------------------------------------------------- output helpers
def to_jsonable(value):
    """Plain JSON values: Fractions as exact strings, numpy arrays as lists, non-finite
    floats as ``null``."""
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, Fraction):
        return str(value)
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        return v if math.isfinite(v) else None
    if value is None or isinstance(value, str):
        return value
    return str(value)


def dumps(value, indent: int = 0) -> str:
    """JSON text: objects one field per line, arrays of scalars (and of arrays of
    scalars, such as point lists) on one line per item."""
    pad, inner = "  " * indent, "  " * (indent + 1)
    if isinstance(value, dict):
        if not value:
            return "{}"
        items = [f"{inner}{json.dumps(k)}: {dumps(v, indent + 1)}" for k, v in value.items()]
        return "{\n" + ",\n".join(items) + "\n" + pad + "}"
    if isinstance(value, list):
        if all(not isinstance(v, (dict, list)) for v in value):
            return json.dumps(value, allow_nan=False)
        items = [f"{inner}{dumps(v, indent + 1)}" for v in value]
        return "[\n" + ",\n".join(items) + "\n" + pad + "]"
    return json.dumps(value, allow_nan=False)


def emit_json(value) -> None:
    """Print ``value`` as JSON on stdout."""
    click.echo(dumps(to_jsonable(value)))


def anchor_json(anchor) -> dict:
    return {"index": list(anchor.index), "knots": [str(k) for k in anchor.knots]}


def anchor_text(anchor) -> str:
    (i, j), (s, t) = anchor.index, anchor.knots
    return f"({i}, {j}) at (s, t) = ({s}, {t})"


def fmt_float(x) -> str:
    x = float(x)
    if math.isinf(x):
        return "inf"
    return f"{x:.3e}"


def common_output_options(f, *, in_place: bool = True):
    """``--force`` (and ``--in-place``) options."""
    f = click.option("--force", is_flag=True,
                     help="Overwrite an existing output file (even the input file).")(f)
    if in_place:
        f = click.option("--in-place", is_flag=True,
                         help="Replace the input file with the result (no -o needed).")(f)
    return f


def json_option(f):
    return click.option("--json", "as_json", is_flag=True,
                        help="Print machine-readable JSON on stdout instead of text.")(f)


def resolve_output(output, in_place: bool, input_path: str, *, required: bool = True):
    """The output path from ``-o`` / ``--in-place`` (usage error when neither is given)."""
    if output is not None and in_place:
        if not _same_file(output, input_path):
            raise click.UsageError("give either -o/--output or --in-place, not both")
    if in_place:
        return input_path
    if output is None and required:
        raise click.UsageError("missing option -o/--output (or pass --in-place)")
    return output


JSON_OUT = {".json": "tsplines JSON"}
PICTURES = {".png": "PNG", ".svg": "SVG", ".pdf": "PDF"}


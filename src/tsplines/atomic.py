"""Atomic file writes: the one primitive behind every file the package writes.

A write goes to a temporary file next to its target (same directory, so the same file
system), is synced to disk, gets the permissions the target would have
(:func:`new_file_mode`) and replaces the target with one :func:`os.replace`; a failure
removes the temporary file, so it never leaves a partial file nor clobbers an existing
one. Errors are :class:`~tsplines.WriteError` with one line naming the target.

Internal interface (names without an underscore but not public API, not in
``tsplines.__all__``), in steps for callers that manage several temporary files
(the command line's ``Staging`` moves them into place together):

* :func:`new_file_mode` -- the existing target's mode, else ``0o666`` minus the umask;
* :func:`temporary_path` -- create an empty temporary file next to a target;
* :func:`move_into_place` -- sync it, give it the target's mode, ``os.replace`` it;

and whole writes built on them: :func:`atomic_path` (a context manager yielding the
temporary path, for writers that want a file name: meshes, ``.iga``, ``.3dm``, STEP,
pictures) and :func:`write_atomically` (a stream, for the formats of :func:`tsplines.write`).
This module imports nothing of the package but :mod:`tsplines.errors`.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from typing import Callable, Iterator

from .errors import WriteError

__all__ = ["atomic_path", "move_into_place", "new_file_mode", "temporary_path",
           "write_atomically"]


def new_file_mode(path: str) -> int:
    """Mode for the written file: the existing file's, else 0o666 minus the umask."""
    try:
        return os.stat(path).st_mode & 0o7777
    except OSError:
        pass
    mask = os.umask(0)  # the only portable way to read the umask
    os.umask(mask)
    return 0o666 & ~mask


def temporary_path(target: str, *, suffix: str = ".tmp") -> str:
    """Create an empty temporary file (mode 0o600) in ``target``'s directory, named
    ``.<target's name>.<random><suffix>``, and return its path (absolute).

    Raises
    ------
    WriteError
        If ``target`` is a directory, or its directory does not exist, is not a directory
        or is not writable (the message says which), or the file cannot be created.
    """
    if os.path.isdir(target):
        raise WriteError(f"cannot write {target}: it is a directory")
    directory = os.path.dirname(os.path.abspath(target))
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{os.path.basename(target)}.", suffix=suffix,
                                   dir=directory)
    except FileNotFoundError:
        raise WriteError(f"cannot write {target}: directory {directory} does not exist") from None
    except NotADirectoryError:
        raise WriteError(f"cannot write {target}: {directory} is not a directory") from None
    except PermissionError:
        raise WriteError(f"cannot write {target}: permission denied in directory "
                         f"{directory}") from None
    except OSError as exc:
        raise WriteError(f"cannot write {target}: {exc.strerror or exc}") from None
    os.close(fd)
    return tmp


def move_into_place(tmp: str, target: str) -> None:
    """Sync the written temporary file ``tmp`` to disk, give it :func:`new_file_mode` of
    ``target`` and move it onto ``target`` (one atomic rename).

    The temporary file stays the caller's: on a failure it is not removed.

    Raises
    ------
    WriteError
        ``cannot write <target>: <reason>`` when syncing, the mode or the rename fails.
    """
    try:
        mode = new_file_mode(target)
        with open(tmp, "rb") as stream:
            os.fsync(stream.fileno())  # the content is on disk before the rename
        os.chmod(tmp, mode)  # mkstemp creates 0o600; keep the usual permissions
        os.replace(tmp, target)
    except OSError as exc:
        raise WriteError(f"cannot write {target}: {exc.strerror or exc}") from exc


def _remove(tmp: str) -> None:
    with contextlib.suppress(OSError):
        os.remove(tmp)


@contextlib.contextmanager
def atomic_path(path) -> Iterator[str]:
    """Context manager yielding a temporary path next to ``path``; on success it replaces
    ``path`` atomically (:func:`move_into_place`), on failure it is removed.

    Raises
    ------
    WriteError
        If the directory does not exist, the temporary file cannot be created or replaced,
        or the body raises ``OSError``; any other exception of the body propagates.
    """
    target = os.fspath(path)
    tmp = temporary_path(target)
    try:
        yield tmp
        move_into_place(tmp, target)
    except WriteError:
        _remove(tmp)
        raise
    except OSError as exc:
        _remove(tmp)
        raise WriteError(f"cannot write {target}: {exc.strerror or exc}") from exc
    except BaseException:
        _remove(tmp)
        raise


def write_atomically(path: str, write_to: Callable, *, binary: bool) -> None:
    """Write through ``write_to(stream)`` (a binary stream, or UTF-8 text with ``"\\n"``
    line ends) into a temporary file, then move it onto ``path`` (:func:`atomic_path`)."""
    with atomic_path(path) as tmp:
        if binary:
            stream = open(tmp, "wb")
        else:
            stream = open(tmp, "w", encoding="utf-8", newline="\n")
        with stream:
            write_to(stream)

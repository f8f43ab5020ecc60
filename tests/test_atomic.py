"""tsplines.atomic, the one atomic writer: its steps, and that io.write, the path writers
(meshes, pictures, ...) and the CLI's Staging fail alike through it."""

from __future__ import annotations

import os
import stat
import tempfile

import pytest

import tsplines
from tsplines import WriteError
from tsplines.atomic import (atomic_path, move_into_place, new_file_mode, temporary_path,
                             write_atomically)
from tsplines.export import write_mesh


def _surface():
    return tsplines.io.example("tensor_grid")


def _umask_mode():
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def test_new_file_mode_is_the_existing_files_else_the_umasks(tmp_path):
    target = tmp_path / "a.txt"
    assert new_file_mode(str(target)) == _umask_mode()
    target.write_text("x")
    target.chmod(0o604)
    assert new_file_mode(str(target)) == 0o604


def test_temporary_path_is_an_empty_private_file_next_to_the_target(tmp_path):
    target = tmp_path / "out.obj"
    tmp = temporary_path(str(target), suffix=".tmp.obj")
    assert os.path.dirname(tmp) == str(tmp_path) and os.path.isabs(tmp)
    name = os.path.basename(tmp)
    assert name.startswith(".out.obj.") and name.endswith(".tmp.obj")
    assert os.path.getsize(tmp) == 0 and stat.S_IMODE(os.stat(tmp).st_mode) == 0o600
    assert not target.exists()


@pytest.mark.parametrize("case, fragment", [
    ("missing", "does not exist"),
    ("file parent", "is not a directory"),
    ("directory", "it is a directory"),
    ("denied", "permission denied in directory"),
    ("other", "Too many open files"),
])
def test_every_writer_fails_alike(tmp_path, monkeypatch, case, fragment):
    """One message per failure, from tsplines.write, write_mesh, atomic_path and the
    Staging of the command line (as a CliError, exit 3)."""
    from tsplines.cli._common import EXIT_WRITE, CliError, Staging
    (tmp_path / "plain").write_text("x")
    folder = {"missing": tmp_path / "missing", "file parent": tmp_path / "plain"}.get(
        case, tmp_path)
    if case in ("denied", "other"):
        error = PermissionError(13, "Permission denied") if case == "denied" else \
            OSError(24, "Too many open files")

        def refuse(*args, **kwargs):
            raise error
        monkeypatch.setattr(tempfile, "mkstemp", refuse)
    stem = "d" if case == "directory" else "x"
    if case == "directory":
        for ext in ("json", "obj", "png"):
            (tmp_path / f"d.{ext}").mkdir()
    before = sorted(os.listdir(tmp_path))
    messages = []
    for ext, write in (("json", lambda p: tsplines.write(_surface(), p)),
                       ("obj", lambda p: write_mesh(_surface(), p)),
                       ("png", lambda p: atomic_path(p).__enter__())):  # as plotting
        target = folder / f"{stem}.{ext}"
        with pytest.raises(WriteError) as info:
            write(target)
        message = str(info.value)
        assert message.startswith(f"cannot write {target}: ") and fragment in message
        messages.append(message.replace(ext, "EXT"))
    with pytest.raises(CliError) as info:
        Staging().path(str(folder / f"{stem}.json"))
    assert info.value.code == EXIT_WRITE
    messages.append(str(info.value).replace("json", "EXT"))
    assert len(set(messages)) == 1, messages
    assert sorted(os.listdir(tmp_path)) == before


def test_move_into_place_keeps_the_mode_and_leaves_a_failed_temporary_file(tmp_path,
                                                                        monkeypatch):
    target = tmp_path / "s.txt"
    target.write_text("old")
    target.chmod(0o640)
    tmp = temporary_path(str(target))
    with open(tmp, "w") as fh:
        fh.write("new")
    move_into_place(tmp, str(target))
    assert target.read_text() == "new" and stat.S_IMODE(target.stat().st_mode) == 0o640
    assert os.listdir(tmp_path) == ["s.txt"]

    tmp = temporary_path(str(target))

    def cross_device(*args):
        raise OSError(18, "Invalid cross-device link")
    monkeypatch.setattr(os, "replace", cross_device)
    with pytest.raises(WriteError, match=f"^cannot write {target}: Invalid cross-device link$"):
        move_into_place(tmp, str(target))
    assert os.path.exists(tmp) and target.read_text() == "new"  # the caller removes tmp


def test_write_atomically_text_and_binary(tmp_path, monkeypatch):
    target = tmp_path / "t.txt"
    write_atomically(str(target), lambda s: s.write("a\nb\n"), binary=False)
    assert target.read_bytes() == b"a\nb\n" and stat.S_IMODE(target.stat().st_mode) == _umask_mode()
    write_atomically(str(target), lambda s: s.write(b"\x00\x01"), binary=True)
    assert target.read_bytes() == b"\x00\x01"

    def full(stream):
        stream.write("half")
        raise OSError(28, "No space left on device")
    with pytest.raises(WriteError, match="No space left on device"):
        write_atomically(str(target), full, binary=False)
    with pytest.raises(KeyError):  # not an OSError: propagates, after the clean-up
        write_atomically(str(target), lambda s: {}["k"], binary=False)
    assert target.read_bytes() == b"\x00\x01" and os.listdir(tmp_path) == ["t.txt"]


def test_staging_commit_wraps_a_failed_move(tmp_path, monkeypatch):
    """Staging keeps its CLI errors: a failed move is a CliError (exit 3) naming the
    target, the staged files are removed and the targets untouched."""
    from tsplines.cli._common import EXIT_WRITE, CliError, Staging
    first, second = tmp_path / "a.json", tmp_path / "b.json"
    second.write_text("old")
    real_replace = os.replace

    def replace(src, dst):
        if os.fspath(dst) == str(second):
            raise OSError(28, "No space left on device")
        real_replace(src, dst)
    monkeypatch.setattr(os, "replace", replace)
    with pytest.raises(CliError) as info:
        with Staging() as staging:
            for target in (first, second):
                with open(staging.path(str(target)), "w") as fh:
                    fh.write("{}")
    assert info.value.code == EXIT_WRITE
    assert str(info.value) == f"cannot write {second}: No space left on device"
    # the first move had happened (each move is one rename), the second target is intact
    assert first.read_text() == "{}" and second.read_text() == "old"
    assert sorted(os.listdir(tmp_path)) == ["a.json", "b.json"]

"""STEP (``.step``, ``.stp``), write-only: :func:`tsplines.export.step.write_step` through
the format registry, so ``tsplines.write(surface, "x.step")`` works. OpenCascade (extra
``tsplines[step]``) is imported only when a file is written."""

from __future__ import annotations

from . import Format, register_format


def _write(surface, stream, *, name: str | None = None) -> None:
    from ..export.step import step_bytes
    stream.write(step_bytes(surface, name=name))


register_format(Format("step", (".step", ".stp"), reader=None, writer=_write, binary=True))

"""The ``tsplines`` command line tool (``pip install 'tsplines[cli]'``); see ``docs/cli.md``.

:func:`main` runs the tool in-process and returns the exit code (tests call it directly);
:func:`entry_point` is the console script. click (and rich, for the progress bar) are
imported only when the tool runs, never by ``import tsplines``.

Exit codes: 0 success, 1 operation not possible (e.g. point not removable), 2 usage or
bad input, 3 write failure, 4 internal error, 130 interrupted. Every error is one line on
stderr. The console script is the launcher ``_tsplines_cli:entry_point``, outside the
package, so that a Ctrl-C while ``import tsplines`` runs is caught as well.
"""

from __future__ import annotations

import importlib
import sys

__all__ = ["COMMANDS", "build", "entry_point", "main"]

COMMANDS = ("info", "evaluate", "insert", "remove", "simplify", "fit", "plot", "export",
            "convert")

INSTALL_HINT = "tsplines: the command line tool needs click and rich: pip install 'tsplines[cli]'"

_HELP = """Cubic T-spline surfaces from the command line.

Read a T-spline (.json), inspect it, evaluate it, refine it, remove control points,
simplify it, draw it and export it. Every command has its own --help with an example.

\b
Examples:
  tsplines info surface.json
  tsplines simplify surface.json -o simple.json --plot before_after.png
  tsplines export surface.json -o surface.stl --resolution 8

\b
Exit codes:
  0  success
  1  operation not possible (e.g. the point is not removable)
  2  usage error or bad input (missing file, invalid T-spline, unknown format, ...)
  3  an output file could not be written (nothing partial is left behind)
  4  internal error (please report it)
  130  interrupted (Ctrl-C)
"""


def build():
    """The click group with every subcommand."""
    import click

    from .. import __version__

    @click.group(help=_HELP, context_settings={"help_option_names": ["-h", "--help"],
                                               "max_content_width": 100})
    @click.version_option(__version__, "-V", "--version", prog_name="tsplines")
    def cli():
        pass

    for name in COMMANDS:
        module = importlib.import_module(f".{name}", __name__)
        command = module.command
        command.callback = _interruptible(command.callback)
        cli.add_command(command, name)
    return cli


class _Interrupted(Exception):
    """Ctrl-C inside a command, carried past click (which would print a blank line)."""


def _interruptible(callback):
    import functools
    if getattr(callback, "_interruptible", False):  # build() runs once per main()
        return callback

    @functools.wraps(callback)
    def run(*args, **kwargs):
        try:
            return callback(*args, **kwargs)
        except KeyboardInterrupt:
            raise _Interrupted() from None
    run._interruptible = True
    return run


def _command_name(args) -> str:
    for a in args:
        if a in COMMANDS:
            return f"tsplines {a}"
    return "tsplines"


def _error(prefix: str, message: str) -> None:
    from ._common import one_line
    print(f"{prefix}: error: {one_line(message)}", file=sys.stderr)


def main(argv=None) -> int:
    """Run the tool with ``argv`` (default ``sys.argv[1:]``); returns the exit code.

    Ctrl-C at any point (importing click, reading, working, writing) gives one line
    ``tsplines COMMAND: error: interrupted ...`` on stderr and 130, never a traceback.
    """
    args = list(sys.argv[1:] if argv is None else argv)
    prefix = _command_name(args)
    written: list = []
    try:
        return _run(args, prefix, written)
    except KeyboardInterrupt:  # during the imports, or in an error handler
        _interrupted(prefix, written)
        return 130


def _interrupted(prefix: str, written, *, echoed: bool = False) -> None:
    """The one line for Ctrl-C; ``echoed``: click has already ended the ``^C`` line."""
    if written:
        done = ", ".join(map(str, written))
        message = f"interrupted after writing {done} (complete); nothing else was written"
    else:
        message = "interrupted; no output was written"
    try:
        # on a terminal the line starts after the "^C" the terminal echoed
        start = "\n" if not echoed and sys.stderr.isatty() else ""
        print(f"{start}{prefix}: error: {message}", file=sys.stderr)
    except (KeyboardInterrupt, OSError, ValueError):  # a second Ctrl-C, stderr closed
        pass


def _run(args, prefix: str, written: list) -> int:
    try:
        import click
    except ImportError:
        print(INSTALL_HINT, file=sys.stderr)
        return 2
    from ..errors import TSplineError
    from . import _common
    from ._common import CliError, EXIT_INTERNAL, EXIT_USAGE, exit_code_for

    no_args = getattr(click.exceptions, "NoArgsIsHelpError", ())  # click >= 8.2
    _common.WRITTEN = written  # the outputs moved into place, for the Ctrl-C message
    try:
        cli = build()
        rv = cli.main(args=args, prog_name="tsplines", standalone_mode=False)
    except no_args as exc:  # bare "tsplines": the overview
        click.echo(exc.ctx.get_help() if exc.ctx is not None else _HELP)
        return 0
    except click.UsageError as exc:
        where = exc.ctx.command_path if exc.ctx is not None else prefix
        hint = f" (see '{where} --help')"
        _error(where, exc.format_message() + hint)
        return EXIT_USAGE
    except click.ClickException as exc:
        _error(prefix, exc.format_message())
        return EXIT_USAGE
    except BrokenPipeError:  # "tsplines evaluate ... | head": the reader left early
        return 1
    except SystemExit as exc:  # click exits by itself on a broken pipe (code 1)
        return exc.code if isinstance(exc.code, int) else 1
    except (_Interrupted, KeyboardInterrupt):
        _interrupted(prefix, written)
        return 130
    except click.Abort:  # Ctrl-C while click parsed the arguments (it printed a newline)
        _interrupted(prefix, written, echoed=True)
        return 130
    except (CliError, TSplineError, OSError) as exc:
        _error(prefix, str(exc) or type(exc).__name__)
        return exit_code_for(exc)
    except Exception as exc:  # a bug: still one line, no traceback
        _error(prefix, f"internal error ({type(exc).__name__}: {exc}); please report it")
        return EXIT_INTERNAL
    finally:
        _common.WRITTEN = []
    return rv if isinstance(rv, int) else 0


def entry_point() -> None:
    """Console script ``tsplines``."""
    code = main()
    try:
        sys.stdout.flush()
    except BrokenPipeError:  # silence Python's complaint when it flushes at exit
        import os
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except KeyboardInterrupt:  # Ctrl-C after the command ended: its exit code stands
        pass
    sys.exit(code)

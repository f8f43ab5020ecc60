"""The ``tsplines`` console script's launcher (the tool itself is :mod:`tsplines.cli`).

It lives outside the ``tsplines`` package on purpose: importing ``tsplines.cli`` first
imports ``tsplines``, hence numpy and scipy, which takes most of the tool's start-up. A
Ctrl-C in that time arrives before any code of the package runs; here it still gives one
line on stderr and exit code 130 instead of Python's traceback (``docs/cli.md``, exit
codes).
"""

import sys


def entry_point() -> None:
    """Console script ``tsplines``: import the tool, then run it."""
    try:
        from tsplines.cli import entry_point as run
    except KeyboardInterrupt:
        try:  # on a terminal the line starts after the "^C" the terminal echoed
            start = "\n" if sys.stderr.isatty() else ""
            print(f"{start}tsplines: error: interrupted; no output was written", file=sys.stderr)
        except (KeyboardInterrupt, OSError, ValueError):
            pass
        sys.exit(130)
    run()

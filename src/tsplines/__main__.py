"""``python -m tsplines``: the command line tool (same as the ``tsplines`` script)."""

from .cli import entry_point

if __name__ == "__main__":
    entry_point()

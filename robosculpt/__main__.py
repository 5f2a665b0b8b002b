"""``python -m robosculpt`` and the console script: the stop signals are noted from the first instant, then the CLI runs."""

from typing import NoReturn

from . import _signals


def entry() -> NoReturn:
    """Note the stop signals (no traceback from a Ctrl-C during the imports), then :func:`robosculpt.cli.run`."""
    _signals.note_from_now()
    from .cli import run

    run()


if __name__ == "__main__":
    entry()

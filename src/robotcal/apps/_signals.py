"""SIGINT and SIGTERM as exceptions: exit status 130 and 143, one line on stderr, no traceback.

:func:`install` makes a signal raise in the main thread (:class:`KeyboardInterrupt` for SIGINT,
:class:`Terminated` for SIGTERM), so that the writers' clean-up runs and no partial output is
left: a result folder is either the complete old one or absent
(:func:`robotcal.io._files.write_folder` writes into a temporary sibling and swaps it in). After
the first signal, further ones are ignored while the command unwinds, so that a second Ctrl-C
cannot interrupt the clean-up. This module imports only :mod:`signal` and :mod:`sys`: the console
script (:mod:`robotcal.apps._entry`) installs the handlers before it imports anything else.
"""

from __future__ import annotations

import signal
import sys

from robotcal.core import TYPE_CHECKING

if TYPE_CHECKING:
    from types import FrameType

EXIT_INTERRUPTED, EXIT_TERMINATED = 130, 143
"""128 + SIGINT and 128 + SIGTERM, as a shell reports a process those signals ended."""


class Terminated(BaseException):
    """SIGTERM arrived: like :class:`KeyboardInterrupt`, not an :class:`Exception`, so that no handler
    of errors catches it, while ``finally`` clauses and the clean-up of temporary files run."""


def _on_signal(signum: int, frame: FrameType | None) -> None:
    ignore()  # one is enough: the command now unwinds, and nothing must interrupt its clean-up
    if signum == signal.SIGTERM:
        raise Terminated
    raise KeyboardInterrupt


def install() -> None:
    """SIGINT raises :class:`KeyboardInterrupt` and SIGTERM :class:`Terminated`, once."""
    signal.signal(signal.SIGINT, _on_signal)
    signal.signal(signal.SIGTERM, _on_signal)


def ignore() -> None:
    """SIGINT and SIGTERM do nothing from now on (the command is done, or unwinding)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)


def stopped(exc: BaseException) -> int:
    """Print the one line of an interrupt on stderr and return its exit status (130 or 143)."""
    terminated = isinstance(exc, Terminated)
    try:
        print(f"robotcal: {'terminated' if terminated else 'interrupted'}", file=sys.stderr, flush=True)
    except (OSError, ValueError):  # stderr is gone (a closed pipe or file): the status still says it
        pass
    return EXIT_TERMINATED if terminated else EXIT_INTERRUPTED

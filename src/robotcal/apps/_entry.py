"""The ``robotcal`` console script: interrupts are handled from the first moment, then the command line runs.

SIGINT (Ctrl-C) ends a command with exit status 130 and SIGTERM with 143, with one line on stderr
(``robotcal: interrupted`` / ``robotcal: terminated``) and no traceback, whatever the command was
doing: importing, parsing, fitting or writing (:mod:`robotcal.apps._signals`). The handlers are
installed before the command line is imported. Before this module runs (the interpreter's own
start-up, a few milliseconds), a signal has the operating system's default effect: the process
ends, having written nothing.
"""

from __future__ import annotations

from robotcal.apps._signals import Terminated, ignore, install, stopped


def main() -> int:
    """The console script: install the SIGINT and SIGTERM handlers, then run :func:`robotcal.apps.cli.main`."""
    install()
    try:
        try:
            from robotcal.apps.cli import main as cli_main

            return cli_main()
        finally:  # done (or exiting through argparse): a late signal must not become a traceback
            ignore()
    except (KeyboardInterrupt, Terminated) as e:  # outside the command's own handling: importing, parsing
        return stopped(e)

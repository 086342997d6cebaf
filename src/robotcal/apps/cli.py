"""The ``robotcal`` command line.

Exit status: 0 on success, 1 when an identification did not converge or is implausible (a result
that must not be trusted), when ``--frame known`` data are plainly not in the base frame, or when
``validate`` finds the calibrated model significantly worse than the frames-only one; 2 on bad input
(the message names the problem on one line), 130 when interrupted (Ctrl-C) and 143 when terminated
(SIGTERM): no partial output is left (the console script is :func:`robotcal.apps._entry.main`, which
handles both signals from the start).

The parser is :mod:`robotcal.apps._parser`, the commands :mod:`robotcal.apps._commands` and
:mod:`robotcal.apps._simulate` (shared helpers in :mod:`robotcal.apps._common`), and the printing,
with the table :data:`PARAMETER_FLAGS` of the command line's words, :mod:`robotcal.apps._printing`.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from robotcal.apps._common import EXIT_BAD_INPUT, EXIT_NOT_CONVERGED, EXIT_OK  # noqa: F401 (the exit statuses)
from robotcal.apps._parser import _glue_dash_values, build_parser
from robotcal.apps._printing import PARAMETER_FLAGS, cli_message, figure  # noqa: F401 (the command line's words)
from robotcal.apps._signals import EXIT_INTERRUPTED, EXIT_TERMINATED, Terminated, stopped  # noqa: F401
from robotcal.core import DataError, ImplausibleError, RobotcalError

__all__ = ["PARAMETER_FLAGS", "build_parser", "cli_message", "figure", "main"]


SEEDS = ("seed", "error_seed", "noise_seed")
"""The seed options; numpy's generators take non-negative integers only."""


def _check_seeds(args: argparse.Namespace) -> None:
    for name in SEEDS:
        value = getattr(args, name, None)
        if value is not None and value < 0:
            raise DataError(f"--{name.replace('_', '-')} must be a non-negative integer, got {value}")


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``robotcal`` console script; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(_glue_dash_values(sys.argv[1:] if argv is None else argv, parser))
    from rich.console import Console  # after parsing: `--help` and usage errors need no rich

    out = Console(stderr=False)
    try:
        _check_seeds(args)
        return int(args.func(args, out))
    except ImplausibleError as e:  # a result that must not be trusted: not bad input, and nothing written
        print(f"robotcal: error: {cli_message(' '.join(str(e).split()))}", file=sys.stderr)
        return EXIT_NOT_CONVERGED
    except RobotcalError as e:
        msg = cli_message(" ".join(str(e).split()))
        print(f"robotcal: error: {msg}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as e:  # the file system refused (permissions, full disk): the user's to fix, never a traceback
        where = f"{e.filename}: " if e.filename else ""
        print(f"robotcal: error: {where}{e.strerror or e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except (KeyboardInterrupt, Terminated) as e:  # outputs are written whole or not at all: nothing partial is left
        return stopped(e)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

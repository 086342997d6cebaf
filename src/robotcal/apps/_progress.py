"""What a long command is doing, while it does it: a rich spinner or bar on a terminal, plain lines elsewhere.

A rich spinner draws nothing when the standard output is not a terminal (a pipe, a CI log, a
file), so there a step of minutes looks like a hang. :func:`activity` then writes plain lines
on the standard error instead, such as ``calibrating ur5e: cross-validating 12 parameters: fold
3/5 (step 4/9, 12 s)``:

* nothing for a command done within :data:`PERIOD_S` (2 s);
* then at most one line per :data:`PERIOD_S`: when the step has changed since the last line,
  or :data:`REPEAT_S` after it when it has not;
* never on the standard output, so ``--json`` output stays one JSON document; ``--quiet``
  prints nothing at all.
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import TextIO

from rich.console import Console

PERIOD_S = 2.0
"""Plain progress lines start after this long and come at most this often, s."""
REPEAT_S = 10.0
"""A step that has not changed is said again after this long, s."""
_TICK_S = 0.25
"""How often the line writer looks at the clock, s."""

Tell = Callable[..., None]
"""``tell(what, done=None, total=None)``: the step under way, and how many of ``total`` steps are done."""


class PlainLines:
    """The plain progress lines of one command (see the module docstring), written by a daemon thread.

    Parameters
    ----------
    name : str
        What the command does (``calibrating ur5e``); every line starts with it.
    stream : text stream
        Where the lines go (the standard error).
    clock : callable, optional
        Seconds, monotonic (``time.monotonic``); a test passes its own.
    """

    def __init__(self, name: str, stream: TextIO, clock: Callable[[], float] = time.monotonic) -> None:
        self.name, self.stream, self.clock = name, stream, clock
        self.start = clock()
        self._state: tuple[str, int | None, int | None] = ("", None, None)
        self._said: tuple[str, int | None] | None = None
        self._last: float | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="robotcal-progress", daemon=True)

    def update(self, what: str, done: int | None = None, total: int | None = None) -> None:
        """The step under way (one assignment: the writer thread reads it whole)."""
        self._state = (what, done, total)

    def line(self, now: float) -> str | None:
        """The line due at ``now`` (s, of ``clock``), or None; a line returned counts as said."""
        elapsed = now - self.start
        what, done, total = self._state
        if elapsed < PERIOD_S:
            return None
        if self._last is not None:
            since = now - self._last
            if since < PERIOD_S or ((what, done) == self._said and since < REPEAT_S):
                return None
        self._said, self._last = (what, done), now
        step = f"step {done + 1}/{total}, " if total is not None and done is not None and done < total else ""
        return f"{self.name}{': ' + what if what else ''} ({step}{elapsed:.0f} s)"

    def _run(self) -> None:
        while not self._stop.wait(_TICK_S):
            text = self.line(self.clock())
            if text is not None:
                self.stream.write(text + "\n")
                self.stream.flush()

    def __enter__(self) -> PlainLines:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()


@contextmanager
def activity(out: Console, name: str, *, quiet: bool = False, json: bool = False, bar: bool = False) -> Iterator[Tell]:
    """Show what a command does while the block runs; yields ``tell(what, done=None, total=None)``.

    Parameters
    ----------
    out : Console
        The command's console on the standard output.
    name : str
        What the command does, e.g. ``calibrating ur5e``.
    quiet : bool
        Show nothing (``--quiet``).
    json : bool
        The standard output carries JSON (``--json``): plain lines on the standard error, terminal or not.
    bar : bool
        On a terminal, a progress bar of the steps (``done`` of ``total``) rather than a spinner.
    """
    if quiet:
        yield lambda what, done=None, total=None: None
    elif json or not out.is_terminal:
        with PlainLines(name, sys.stderr) as lines:
            yield lines.update
    elif bar:
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

        with Progress(
            TextColumn("{task.description}"), BarColumn(), TimeElapsedColumn(), console=out, transient=True
        ) as progress:
            task = progress.add_task(name, total=1)

            def tell(what: str, done: int | None = None, total: int | None = None) -> None:
                progress.update(task, description=what, completed=done, total=total)

            yield tell
    else:
        with out.status(name) as status:
            yield lambda what, done=None, total=None: status.update(what)

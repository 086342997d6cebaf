"""What the commands share: exit statuses, the robot and data options read, numeric checks, output locks."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from typing import TYPE_CHECKING, overload

from robotcal.apps._printing import cli_message

if TYPE_CHECKING:  # imported where used, so that `robotcal --help` stays light (bench/startup_bench.py)
    import numpy as np


EXIT_OK, EXIT_NOT_CONVERGED, EXIT_BAD_INPUT = 0, 1, 2


def _shown(args: argparse.Namespace) -> dict[str, bool]:
    """How a command shows its progress (:func:`~robotcal.apps._progress.activity`): not with --quiet,
    on the standard error with --json."""
    return {"quiet": bool(getattr(args, "quiet", False)), "json": bool(getattr(args, "json", False))}


@overload
def _floats(text: str, n: int, what: str) -> np.ndarray: ...


@overload
def _floats(text: str | None, n: int, what: str) -> np.ndarray | None: ...


def _floats(text: str | None, n: int, what: str) -> np.ndarray | None:
    import numpy as np

    from robotcal.core import DataError

    if text is None:
        return None
    try:
        vals = np.array([float(v) for v in text.split(",")])
    except ValueError:
        raise DataError(f"{what}: expected {n} comma-separated numbers, got {text!r}") from None
    if vals.shape != (n,) or not np.all(np.isfinite(vals)):
        raise DataError(f"{what}: expected {n} comma-separated finite numbers, got {text!r}")
    return vals


def _given(args: argparse.Namespace, *dests: str) -> list[str]:
    """The flags (``--device-frame`` for ``device_frame``) of the options among ``dests`` that the command
    line set, in that order."""
    return ["--" + d.replace("_", "-") for d in dests if getattr(args, d)]


def _check_number(value: float, flag: str, unit: str, *, zero: bool = False) -> None:
    """Refuse NaN, infinities and values <= 0 (< 0 with ``zero``) of a numeric option, naming it."""
    import numpy as np

    from robotcal.core import DataError

    if not np.isfinite(value) or value < 0 or (value == 0 and not zero):
        raise DataError(
            f"{flag} must be a finite {'non-negative' if zero else 'positive'} number ({unit}), got {value:g}"
        )


def _with_marker(model, text: str | None):
    """``model`` with its tool point moved by ``--marker X,Y,Z`` (m, in the tool frame)."""
    from dataclasses import replace

    import numpy as np

    marker = _floats(text, 3, "--marker")
    if marker is None:
        return model
    tool = np.array(model.tool)
    tool[:3, 3] += tool[:3, :3] @ marker
    return replace(model, tool=tool)


def _refuse_second_marker(args: argparse.Namespace) -> None:
    """Refuse ``--marker`` on a ``simulate --truth`` file whose tool point carries its simulation's marker
    already: the new one would be added on top of it. The message names both markers."""
    from pathlib import Path

    from robotcal.core import DataError
    from robotcal.simulation import truth_marker

    if not getattr(args, "marker", None) or not Path(str(args.model)).is_file():
        return
    had = truth_marker(args.model)
    if had is None:
        return
    raise DataError(
        f"--marker {args.marker}: {args.model} is a truth file whose tool point already carries the marker "
        f"{','.join(f'{v:g}' for v in had)} (m, tool frame) of the simulation that wrote it; a second marker would "
        "be added on top of it. Leave out --marker to measure the same point, or draw the same robot with another "
        "marker from the model it was drawn from (--model NOMINAL --errors ... --error-seed S --marker X,Y,Z)"
    )


def _names(text: str | None) -> list[str] | None:
    return None if text is None else [t.strip() for t in text.split(",") if t.strip()]


def _robot(args: argparse.Namespace, as_built: bool = False, kinematic: bool = False, repair: bool = False):
    """The model of the shared robot options (``_model_options``); chain errors name the options.

    ``kinematic``: the command uses the kinematics only, so invalid inertias are warnings (the link
    read without them); ``repair``: they are made consistent, with a warning, as ``--repair-inertia``
    asks. The reader's warnings and notes (the chain chosen) are printed with the command line's words.
    """
    import warnings

    from rich.console import Console
    from rich.markup import escape

    from robotcal.core import RobotcalNote, RobotcalWarning
    from robotcal.io import load_robot

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", RobotcalWarning)
        model = load_robot(
            args.model,
            base_link=args.base_link,
            tip_link=args.tip_link,
            tip_site=args.tip_site,
            as_built=as_built,
            repair_inertia=args.repair_inertia or repair,
            kinematic=kinematic,
        )
    said = [w for w in caught if issubclass(w.category, RobotcalWarning)]
    args.model_warnings = [cli_message(str(w.message)) for w in said]  # for result.json
    for w, text in zip(said, args.model_warnings):
        if not getattr(args, "quiet", False):
            label = "[cyan]note:[/cyan]" if issubclass(w.category, RobotcalNote) else "[yellow]warning:[/yellow]"
            Console(stderr=True).print(f"{label} {escape(text)}", highlight=False)
    return model


def _read(args: argparse.Namespace, model):
    from robotcal.io import read_measurements

    return read_measurements(
        args.data,
        model,
        joints=_names(args.joints),
        position=_names(args.position),
        orientation=_names(args.orientation),
        length_unit=args.length_unit,
        angle_unit=args.angle_unit,
        drop_invalid=args.drop_invalid,
        joint_limits=args.joint_limits,
        max_position=_max_position(args),
    )


def _max_position(args: argparse.Namespace) -> float:
    _check_number(args.max_position, "--max-position", "m")
    return args.max_position


def _check_out(path, force: bool) -> None:
    """Refuse an unusable --out before any work is done (the library checks again under its lock)."""
    from robotcal.io import check_output_folder

    check_output_folder(path, force)


@contextmanager
def _locked(path, args: argparse.Namespace) -> Iterator[None]:
    """Hold the lock of an output folder for the whole command: a second run into it is refused at once.

    What the lock's clean-up did (a temporary sibling of an interrupted run removed) is a note.
    """
    from robotcal.io import folder_lock

    with ExitStack() as stack:
        with _noted(args, "note"):
            stack.enter_context(folder_lock(path))
        yield


@contextmanager
def _noted(args: argparse.Namespace, word: str) -> Iterator[None]:
    """The library's RobotcalWarnings inside the block, as one ``robotcal: WORD: ...`` line each on stderr."""
    import warnings

    from robotcal.core import RobotcalWarning

    caught: list[warnings.WarningMessage] = []
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", RobotcalWarning)
            yield
    finally:
        for w in caught:
            if not issubclass(w.category, RobotcalWarning):  # not ours: as Python would have shown it
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
            elif not (args.quiet or getattr(args, "json", False)):
                print(f"robotcal: {word}: {w.message}", file=sys.stderr)

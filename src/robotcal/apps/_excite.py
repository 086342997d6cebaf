"""The ``excite`` command: an optimised Fourier excitation trajectory for dynamic identification.

The regressor whose condition number is minimised is the joint-torque regressor of
:func:`robotcal.kinematics.torque_regressor` (standard inertial parameters and friction per joint),
its base columns chosen by pivoted QR on random states within the limits. The library is imported
inside the functions, so that ``robotcal --help`` stays light.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from robotcal.apps._common import EXIT_OK, _check_number, _locked, _robot, _shown
from robotcal.core import DataError

if TYPE_CHECKING:
    from rich.console import Console

VELOCITY_DEFAULT, ACCELERATION_DEFAULT = 1.0, 3.0
"""``--max-velocity`` (rad/s) and ``--max-acceleration`` (rad/s^2) when not given: robot files here carry no speed limits."""


def add_excite(sub: Any, model_options: Callable[[Any], None], output_options: Callable[[Any, str], None]) -> None:
    """The ``excite`` subcommand and its options (``model_options``, ``output_options``: the parser's shared ones)."""
    ex = sub.add_parser(
        "excite",
        help="design an excitation trajectory (Fourier series) for dynamic identification",
        description="Optimise the coefficients of a finite Fourier series per joint for the condition "
        "number (or log-determinant) of the joint-torque base regressor, within the joint position, "
        "velocity and acceleration limits at every time, starting and ending at rest; write it sampled as CSV.",
    )
    model_options(ex)
    ex.add_argument("--duration", type=float, required=True, metavar="T", help="trajectory length, s")
    ex.add_argument("--harmonics", type=int, default=5, metavar="H", help="harmonics per joint, >= 2 (default: 5)")
    ex.add_argument("--base-frequency", type=float, metavar="HZ", help="base frequency, Hz (default: 1 / T)")
    for flag, unit, default in (
        ("velocity", "rad/s", VELOCITY_DEFAULT),
        ("acceleration", "rad/s^2", ACCELERATION_DEFAULT),
    ):
        ex.add_argument(
            f"--max-{flag}",
            metavar="V[,V...]",
            help=f"joint {flag} limit, {unit}: one value or one per joint (default: {default:g}; robot files have none)",
        )
    ex.add_argument("--criterion", default="cond", choices=["cond", "logdet"], help="what to optimise (default: cond)")
    ex.add_argument(
        "--samples", type=int, default=100, metavar="N", help="times the regressor is evaluated at (default: 100)"
    )
    ex.add_argument(
        "--evaluations",
        type=int,
        default=1000,
        metavar="E",
        help="most regressor evaluations, a hard cap: 1 for the reference columns, 1 per start, the rest "
        "for the refinement; 0: none (default: 1000)",
    )
    ex.add_argument("--starts", type=int, default=3, metavar="K", help="random starts (default: 3)")
    ex.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the random starts (default: 0)")
    ex.add_argument(
        "--sample-rate", type=float, default=100.0, metavar="HZ", help="rows per second of the CSV (default: 100)"
    )
    ex.add_argument("--out", required=True, metavar="FILE", help="CSV: time, q_<joint>, qd_<joint>, qdd_<joint>")
    output_options(ex, "print the design as JSON")
    ex.set_defaults(func=_cmd_excite)


def _limit(text: str | None, flag: str, default: float, unit: str, n: int) -> tuple[Any, str]:
    import numpy as np

    if text is None:
        return default, f"{default:g} {unit} (the {flag} default: the model has none)"
    try:
        v = np.array([float(x) for x in text.split(",")])
    except ValueError:
        raise DataError(f"{flag}: expected numbers separated by commas, got {text!r}") from None
    if not np.all(np.isfinite(v) & (v > 0)):
        raise DataError(f"{flag} must be positive, got {text!r}")
    if v.size not in (1, n):
        raise DataError(f"{flag}: give one value or {n} (one per joint), got {v.size}")
    return v, f"{text} {unit} ({flag})"


def _regressor(model):
    """``regressor(q, qd, qdd) -> (N*n, K)`` of the model's joint-torque regressor."""
    from robotcal.kinematics import torque_regressor

    def regressor(q, qd, qdd):
        Y = torque_regressor(model, q, qd, qdd)
        return Y.reshape(-1, Y.shape[-1])

    return regressor


def _checks(args: argparse.Namespace) -> None:
    _check_number(args.duration, "--duration", "s")
    _check_number(args.sample_rate, "--sample-rate", "Hz")
    if args.base_frequency is not None:
        _check_number(args.base_frequency, "--base-frequency", "Hz")
    for flag, v, least in (
        ("--harmonics", args.harmonics, 2),
        ("--samples", args.samples, 2),
        ("--starts", args.starts, 1),
    ):
        if v < least:
            raise DataError(f"{flag} must be at least {least}, got {v}")
    if not (args.evaluations == 0 or args.evaluations >= 1 + args.starts):
        raise DataError(
            f"--evaluations counts every regressor evaluation, the reference columns and the {args.starts} "
            f"--starts included: it must be at least {1 + args.starts} (or 0: no refinement), got {args.evaluations}"
        )
    if args.duration * args.sample_rate > 1e7:
        raise DataError(f"--duration x --sample-rate gives {args.duration * args.sample_rate:.3g} rows: at most 1e7")


def _cmd_excite(args: argparse.Namespace, out: Console) -> int:
    from robotcal.io import check_output_file

    _checks(args)
    check_output_file(args.out)
    with _locked(args.out, args):
        return _excite(args, out)


def _excite(args: argparse.Namespace, out: Console) -> int:
    import numpy as np

    from robotcal.apps._progress import activity
    from robotcal.design import excitation_limits, limit_violations, optimise_excitation
    from robotcal.io import write_trajectory

    model = _robot(args, kinematic=True)
    v, v_said = _limit(args.max_velocity, "--max-velocity", VELOCITY_DEFAULT, "rad/s", model.n_joints)
    a, a_said = _limit(args.max_acceleration, "--max-acceleration", ACCELERATION_DEFAULT, "rad/s^2", model.n_joints)
    limits = excitation_limits(model, velocity=v, acceleration=a)
    with activity(out, f"optimising an excitation of {model.name}", **_shown(args)):
        d = optimise_excitation(
            _regressor(model),
            limits,
            duration=args.duration,
            harmonics=args.harmonics,
            samples=args.samples,
            base_frequency=args.base_frequency,
            criterion=args.criterion,
            seed=args.seed,
            starts=args.starts,
            max_evaluations=args.evaluations,
        )
    assert not limit_violations(d.trajectory, limits)
    t = np.arange(int(round(args.duration * args.sample_rate)) + 1) / args.sample_rate
    q, qd, qdd = d.trajectory.evaluate(t)
    f = d.trajectory.base_frequency
    summary = {
        "out": str(args.out),
        "model": model.name,
        **d.to_dict(),
        "velocity_limit": v_said,
        "acceleration_limit": a_said,
        "highest_harmonic_hz": f * args.harmonics,
    }
    comment = (
        f"robotcal excite: model={model.name} duration={args.duration:g} harmonics={args.harmonics} "
        f"base_frequency={f:g} criterion={args.criterion} value={d.score:.6g} (best random start "
        f"{d.start_score:.6g}) velocity={v_said} acceleration={a_said} seed={args.seed}"
    )
    write_trajectory(args.out, t, q, qd, qdd, model.joint_names, trajectory=d.trajectory.to_dict(), comment=comment)
    if args.json:
        print(json.dumps(summary, indent=2))
    elif not args.quiet:
        _print(out, model, d, args, v_said, a_said)
    return EXIT_OK


def _print(out: Console, model, d, args: argparse.Namespace, v_said: str, a_said: str) -> None:
    f = d.trajectory.base_frequency
    name = "condition number" if d.criterion == "cond" else "-log det"
    out.print(
        f"Excitation of {model.name}: {args.harmonics} harmonics of {f:.4g} Hz over {args.duration:g} s, "
        f"{len(d.columns)} base regressor columns; {name} {d.score:.4g} (best of {args.starts} random "
        f"starts: {d.start_score:.4g}; {d.evaluations} evaluations; {d.to_dict()['search']})"
    )
    out.print(
        f"Limits at every time: positions from the model, velocity {v_said}, acceleration {a_said}; checked on a grid of 64 samples per period of the highest harmonic with a Bernstein margin"
    )
    out.print(f"Highest harmonic {f * args.harmonics:.4g} Hz: filter the log's torques above it (--cutoff)")
    out.print(f"Wrote {args.out}")

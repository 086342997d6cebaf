"""``simulate --kind torque``: a joint-torque log of a robot driven along an excitation in MuJoCo, as CSV.

The log looks like a real drive's (:class:`robotcal.simulation.LogFormat`): a sample rate, timestamp
jitter, torque noise, rests at both ends, and through a :class:`robotcal.measure.Drive` motor-side
positions with reduction ratios and a coupling, currents with drive gains, sign flips and zero
offsets. The library is imported inside the functions, so that ``robotcal --help`` stays light.
"""

from __future__ import annotations

import argparse
import json
from typing import TYPE_CHECKING, Any

from robotcal.apps._common import EXIT_OK, _check_number, _floats, _given
from robotcal.core import DataError

if TYPE_CHECKING:
    from rich.console import Console

DEFAULT_HARMONICS, DEFAULT_VELOCITY, DEFAULT_ACCELERATION = 5, 1.0, 3.0
"""The random Fourier excitation simulated without ``--excitation``: harmonics of 1/duration Hz, within rad/s, rad/s^2."""


def torque_options(sm: Any) -> None:
    """The options of ``simulate --kind torque`` (a group of the simulate parser)."""
    g = sm.add_argument_group("--kind torque: a joint-torque log along an excitation (CSV)")
    g.add_argument(
        "--excitation",
        metavar="FILE",
        help="trajectory CSV of robotcal excite (default: a seeded random "
        "Fourier excitation of 5 harmonics of 1/--duration Hz, within 1 rad/s and 3 rad/s^2)",
    )
    g.add_argument("--sample-rate", type=float, default=1000.0, metavar="HZ", help="log rate, Hz (default: 1000)")
    g.add_argument("--jitter", type=float, default=0.0, metavar="S", help="timestamps late by up to S s (default: 0)")
    g.add_argument("--torque-noise", default="0", metavar="NM[,...]", help="torque noise std, N m (default: 0)")
    g.add_argument("--viscous", default="0", metavar="NMS[,...]", help="viscous friction, N m s/rad (default: 0)")
    g.add_argument("--coulomb", default="0", metavar="NM[,...]", help="Coulomb friction, N m (default: 0)")
    g.add_argument("--rest", default="0,0", metavar="S,S", help="rest before and after the motion, s (default: 0,0)")
    g.add_argument("--ratios", metavar="R[,...]", help="log motor-side positions: reduction ratios (e.g. -48)")
    g.add_argument(
        "--coupling",
        metavar="M,J=C[;...]",
        help="coupling terms: motor M (1-based) also turns C times joint J, e.g. 6,5=0.5 (a coupled wrist)",
    )
    g.add_argument("--gains", metavar="K[,...]", help="log currents, A: drive gains, N m per A at the motor")
    g.add_argument("--signs", metavar="S[,...]", help="+1 or -1 per logged effort (sign flips)")
    g.add_argument("--offsets", metavar="DEG[,...]", help="the log's reading of each joint at the model's zero, deg")


def _values(text: str | None, flag: str, n: int) -> Any:
    """One value or n values of a comma list (None for None)."""
    import numpy as np

    if text is None:
        return None
    try:
        v = np.array([float(x) for x in text.split(",")])
    except ValueError:
        raise DataError(f"{flag}: expected numbers separated by commas, got {text!r}") from None
    if v.size not in (1, n) or not np.all(np.isfinite(v)):
        raise DataError(f"{flag}: give one finite value or {n} (one per joint), got {text!r}")
    return v if v.size == n else np.full(n, v[0])


def _coupling(text: str | None, n: int) -> Any:
    """The coupling matrix of ``--coupling M,J=C;...`` (identity plus the terms)."""
    import numpy as np

    if text is None:
        return None
    C = np.eye(n)
    for term in text.split(";"):
        try:
            where, value = term.split("=")
            m, j = (int(x) for x in where.split(","))
            C[m - 1, j - 1] = float(value)
            if not (1 <= m <= n and 1 <= j <= n):
                raise ValueError
        except (ValueError, IndexError):
            raise DataError(f"--coupling: {term!r} is not M,J=C with motor and joint in 1..{n}") from None
    return C


def drive_options(args: argparse.Namespace, model: Any) -> Any:
    """The :class:`~robotcal.measure.Drive` of the options ``--ratios``, ``--coupling``, ``--gains``, ``--signs``
    and ``--offsets`` (degrees), for a log that is written or read."""
    import numpy as np

    from robotcal.measure import Drive

    n = model.n_joints
    offsets = _values(args.offsets, "--offsets", n)
    return Drive.of(
        model.joint_names,
        ratios=_values(args.ratios, "--ratios", n),
        coupling=_coupling(args.coupling, n),
        gains=_values(args.gains, "--gains", n),
        signs=_values(args.signs, "--signs", n),
        offsets=None if offsets is None else np.radians(offsets),
    )


def _log_format(args: argparse.Namespace, model) -> Any:
    import numpy as np

    from robotcal.simulation import LogFormat

    n = model.n_joints
    _check_number(args.sample_rate, "--sample-rate", "Hz")
    _check_number(args.jitter, "--jitter", "s", zero=True)
    rest = _floats(args.rest, 2, "--rest")
    drive = drive_options(args, model)
    noise = _values(args.torque_noise, "--torque-noise", n)
    if np.any(noise < 0) or np.any(rest < 0):
        raise DataError("--torque-noise and --rest must be non-negative")
    return LogFormat(
        sample_rate=args.sample_rate,
        jitter=args.jitter,
        torque_noise=tuple(noise),
        drive=drive,
        rest=(rest[0], rest[1]),
    )


def _excitation(args: argparse.Namespace, model) -> Any:
    from robotcal.design import FourierTrajectory, excitation_limits, random_excitation
    from robotcal.io import read_trajectory_header

    if args.excitation is not None:
        tr = FourierTrajectory.from_dict(read_trajectory_header(args.excitation))
        if tr.n_joints != model.n_joints:
            raise DataError(
                f"{args.excitation}: the excitation has {tr.n_joints} joints, {model.name!r} {model.n_joints}"
            )
        return tr
    lim = excitation_limits(model, velocity=DEFAULT_VELOCITY, acceleration=DEFAULT_ACCELERATION)
    return random_excitation(lim, base_frequency=1.0 / args.duration, harmonics=DEFAULT_HARMONICS, seed=args.seed)


def _checks(args: argparse.Namespace) -> None:
    given = _given(
        args,
        "poses",
        "random",
        "orientation",
        "device_frame",
        "truth",
        "marker",
        "noise_mm",
        "joint_noise_mrad",
        "noise_mrad",
    )
    if given:
        raise DataError(f"{given[0]} does not apply to --kind torque (its noise is --torque-noise)")
    if args.errors or args.gain_errors is not None:
        raise DataError(
            "--errors and --gain-errors do not apply to --kind torque: simulate the as-built robot of the "
            "file with --as-built, or a --model file of the robot to simulate"
        )
    if not str(args.out).lower().endswith(".csv"):
        raise DataError(f"--kind torque writes a CSV log: --out {args.out} does not end in .csv")
    _check_number(args.duration, "--duration", "s")


def simulate_torque_log(args: argparse.Namespace, out: Console, model) -> int:
    """Simulate ``model`` (the robot of --model, as built with --as-built) and write its torque log to --out."""
    import numpy as np

    from robotcal.apps._common import _shown
    from robotcal.apps._progress import activity
    from robotcal.io import ServoSettings
    from robotcal.simulation import simulate_torques

    _checks(args)
    n = model.n_joints
    fmt = _log_format(args, model)
    friction = {k: _values(getattr(args, k), f"--{k}", n) for k in ("viscous", "coulomb")}
    if any(np.any(v < 0) for v in friction.values()):
        raise DataError("--viscous and --coulomb friction must be non-negative")
    traj = _excitation(args, model)
    servo = ServoSettings(kp=args.kp, bandwidth=args.servo_bandwidth)
    with activity(out, f"simulating the torques of {model.name} in MuJoCo", **_shown(args)):
        s = simulate_torques(model, traj, duration=args.duration, **friction, log=fmt, servo=servo, seed=args.seed)
    s.write(args.out)
    said = args.excitation or (
        f"a seeded random Fourier excitation ({DEFAULT_HARMONICS} harmonics of {1 / args.duration:.4g} Hz within "
        f"{DEFAULT_VELOCITY:g} rad/s and {DEFAULT_ACCELERATION:g} rad/s^2, seed {args.seed}; give --excitation FILE "
        "for a designed one)"
    )
    summary = {"out": str(args.out), "samples": len(s.truth), "excitation": said, **s.meta}
    if args.json:
        print(json.dumps(summary, indent=2))
    elif not args.quiet:
        kind = "currents" if fmt.drive is not None and fmt.drive.gains is not None else "torques"
        out.print(
            f"Wrote {len(s.truth)} samples of {model.name}'s joint {kind} at {args.sample_rate:g} Hz "
            f"({args.duration:g} s of {said}, rests {fmt.rest[0]:g} s and {fmt.rest[1]:g} s) to {args.out}"
        )
    return EXIT_OK

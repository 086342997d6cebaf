"""The ``simulate`` command: its options checked and turned into a :func:`robotcal.simulation.study`,
whose files it writes and whose summary it prints.

The library is imported inside the functions, so that ``robotcal --help`` stays light.
"""

from __future__ import annotations

import argparse
from contextlib import ExitStack
from typing import TYPE_CHECKING, Any

from robotcal.apps._common import (
    EXIT_OK,
    _check_number,
    _floats,
    _given,
    _locked,
    _names,
    _refuse_second_marker,
    _robot,
    _shown,
)
from robotcal.apps._compliance import simulated_compliance
from robotcal.apps._drift import drift_plan
from robotcal.apps._printing import _print_simulated
from robotcal.core import DataError

if TYPE_CHECKING:  # imported where used, so that `robotcal --help` stays light (bench/startup_bench.py)
    from rich.console import Console


MAX_ERRORS = 1000.0
"""Largest ``simulate --errors`` standard deviation, mm and mrad: beyond, an as-built arm is no arm."""


MAX_GAIN_PPM = 1e4
"""Largest ``simulate --gain-errors`` standard deviation, ppm (1 %): beyond, an encoder is no encoder."""


KINDS = ("point", "plane", "distance")
"""What ``--kind`` lists (:data:`robotcal.simulation._study.KINDS`, not imported: ``robotcal --help`` stays light)."""


def _kinds(args: argparse.Namespace) -> list[str]:
    """The measurement kinds of ``simulate --kind`` (a comma list of point, plane, distance)."""
    kinds = _names(args.kind) or []
    bad = [k for k in kinds if k not in KINDS]
    if bad or not kinds or len(set(kinds)) != len(kinds):
        raise DataError(f"--kind must list some of {', '.join(KINDS)} once each, got {args.kind!r}")
    if "point" not in kinds:
        given = _given(args, "poses", "random", "orientation", "device_frame")
        if given:
            raise DataError(f"{given[0]} applies to --kind point (the tool positions), not to {args.kind}")
    for flag, v in (("--planes", args.planes), ("--contacts", args.contacts), ("--pairs", args.pairs)):
        if v < 1:
            raise DataError(f"{flag} must be a positive count, got {v}")
    if args.contacts < 3:
        raise DataError(f"--contacts must be at least 3 (contacts per plane), got {args.contacts}")
    _check_number(args.bar_length, "--bar-length", "m")
    return [k for k in KINDS if k in kinds]


def _simulate_checks(args: argparse.Namespace) -> list[str]:
    """Refuse inconsistent ``simulate`` options before any work; returns the kinds to simulate."""
    if args.noise_mrad and not args.orientation:
        raise DataError("--noise-mrad is the orientation noise: it needs --orientation")
    _check_number(args.noise_mrad, "--noise-mrad", "mrad", zero=True)
    _check_number(args.noise_mm, "--noise-mm", "mm", zero=True)
    _check_number(args.joint_noise_mrad, "--joint-noise-mrad", "mrad", zero=True)
    if args.orientation and str(args.out).lower().endswith(".csv"):
        raise DataError("--orientation: a CSV output holds positions only; write the native .npz instead")
    if args.poses is not None and args.random is not None:
        raise DataError("give either --poses or --random, not both")
    if args.random is not None and args.random < 1:
        raise DataError(f"--random must be a positive number of poses, got {args.random}")
    _check_number(args.duration, "--duration", "s")
    _check_number(args.sample_dt, "--sample-dt", "s")
    _check_number(args.settle_time, "--settle-time", "s")
    _check_number(args.kp, "--kp", "N m/rad", zero=True)
    _check_number(args.servo_bandwidth, "--servo-bandwidth", "Hz", zero=True)
    if args.kp == 0 and args.servo_bandwidth == 0:
        raise DataError("--kp 0 with --servo-bandwidth 0 leaves the joints without stiffness")
    _refuse_second_marker(args)
    if args.poses is None and args.random is None and args.sample_dt > args.duration:
        raise DataError(f"--sample-dt {args.sample_dt:g} s is longer than --duration {args.duration:g} s")
    return _kinds(args)


def _simulated_robot(args: argparse.Namespace):
    """The robot of --model to simulate (its as-built one with --as-built).

    The simulator needs consistent mass properties: invalid ones are made consistent, with a
    warning naming the link and what was changed, whether or not --repair-inertia is given.
    """
    from robotcal.core import ModelError

    try:
        return _robot(args, as_built=args.as_built, repair=True)
    except ModelError as e:
        if args.as_built and "no 'as_built' section" in str(e):
            raise ModelError(
                f"{e}; a --truth file is the simulated robot itself: simulate it with --model FILE, without --as-built"
            ) from None
        raise


def _as_built(args: argparse.Namespace) -> dict[str, Any]:
    """``errors=``, ``gain_std=`` and ``marker=`` of the study, from --errors, --gain-errors and --marker."""
    import numpy as np

    gains = args.gain_errors
    if gains is not None and not (np.isfinite(gains) and 0 <= gains <= MAX_GAIN_PPM):
        raise DataError(f"--gain-errors must be between 0 and {MAX_GAIN_PPM:g} (ppm), got {gains:g}")
    errors = None
    if args.errors:
        mm, mrad = _floats(args.errors, 2, "--errors")
        if not (0 <= mm <= MAX_ERRORS and 0 <= mrad <= MAX_ERRORS):
            raise DataError(
                f"--errors {args.errors}: the standard deviations of the as-built errors must be between 0 and "
                f"{MAX_ERRORS:g} (mm, mrad)"
            )
        errors = (mm * 1e-3, mrad * 1e-3)
    gain_std = None if gains is None else gains * 1e-6
    return {"errors": errors, "gain_std": gain_std, "marker": _floats(args.marker, 3, "--marker")}


def _point_plan(args: argparse.Namespace, model, kinds: list[str], warnings: list[str]):
    """The study's :class:`~robotcal.simulation.PointPlan` of --poses, --random, --trajectory, --device-frame."""
    import numpy as np

    from robotcal.io import read_poses
    from robotcal.simulation import PointPlan

    if "point" not in kinds:
        return PointPlan()
    q = None
    if args.poses is not None:
        q = read_poses(args.poses, model, joint_limits=args.joint_limits, warnings=warnings)
    device = _floats(args.device_frame, 6, "--device-frame")  # x, y, z in m, roll, pitch, yaw in deg
    return PointPlan(
        poses=q,
        random=args.random,
        trajectory=args.trajectory,
        duration=args.duration,
        sample_dt=args.sample_dt,
        device_frame=None if device is None else tuple(np.r_[device[:3], np.radians(device[3:])]),
        orientation=args.orientation,
    )


def _study_options(args: argparse.Namespace, model, kinds: list[str], warnings: list[str]) -> dict[str, Any]:
    """The keyword arguments of :func:`robotcal.simulation.study` that the options give."""
    from robotcal.io import ServoSettings
    from robotcal.simulation import Noise, SetPlan

    gravcomp = {"auto": None, "on": True, "off": False}[args.gravity_compensation]
    return {
        "kinds": kinds,
        "points": _point_plan(args, model, kinds, warnings),
        "sets": SetPlan(planes=args.planes, contacts=args.contacts, pairs=args.pairs, bar_length=args.bar_length),
        "noise": Noise(
            position=args.noise_mm * 1e-3, joint=args.joint_noise_mrad * 1e-3, orientation=args.noise_mrad * 1e-3
        ),
        **_as_built(args),
        "servo": ServoSettings(kp=args.kp, bandwidth=args.servo_bandwidth, gravity_compensation=gravcomp),
        "settle_time": args.settle_time,
        "seed": args.seed,
        "error_seed": args.error_seed,
        "noise_seed": args.noise_seed,
        "drift": drift_plan(args),
        "compliance": simulated_compliance(args, model),
    }


def _not_settled(args: argparse.Namespace, e) -> str:
    """A pose that did not settle, in the command line's words: which pose, what happened, what to change."""
    hint = "raise --settle-time, --servo-bandwidth or --kp"
    hint += "" if e.gravity_compensation else ", or give --gravity-compensation on"
    if e.kind != "point":
        return f"--kind {args.kind}: a pose {e.detail}; {hint}"
    where = f"pose {e.pose + 1} of {e.count}" + (f" in {args.poses}" if args.poses is not None else " (--random)")
    return f"{where} (q = [{', '.join(f'{v:.4g}' for v in e.command)}]) {e.detail}; {hint}"


def _cmd_simulate(args: argparse.Namespace, out: Console) -> int:
    from robotcal.io import check_output_file

    if args.kind == "torque":  # a joint-torque log: robotcal.apps._torquesim
        from robotcal.apps._torquesim import simulate_torque_log

        check_output_file(args.out)
        with _locked(args.out, args):
            return simulate_torque_log(args, out, _simulated_robot(args))
    kinds = _simulate_checks(args)
    outputs = [p for p in (args.out, args.truth) if p]
    for path in outputs:  # before any work: every output can be written
        check_output_file(path)
    with ExitStack() as stack:  # and no other run writes them meanwhile
        for path in outputs:
            stack.enter_context(_locked(path, args))
        return _simulate(args, out, kinds)


def _simulate(args: argparse.Namespace, out: Console, kinds: list[str]) -> int:
    from robotcal.apps._progress import activity
    from robotcal.core import SimulationError
    from robotcal.simulation import SettleError, study

    model = _simulated_robot(args)
    warnings: list[str] = []
    options = _study_options(args, model, kinds, warnings)
    try:
        with activity(out, f"simulating {model.name} in MuJoCo", **_shown(args)):
            s = study(model, **options)
    except SettleError as e:
        raise SimulationError(_not_settled(args, e)) from None
    s.write(args.out, truth=args.truth, length_unit=args.length_unit or "m", angle_unit=args.angle_unit or "rad")
    _print_simulated(args, list(s.blocks), model, s.meta, warnings, out)
    return EXIT_OK

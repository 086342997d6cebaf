"""``robotcal dynamics``: identify a robot's inertia and friction from a joint-torque log.

The log is read and filtered with the torque-log options (:mod:`robotcal.apps._logoptions`), the
robot gets its dynamic families (:func:`robotcal.model.with_dynamics`), and
:func:`robotcal.workflow.calibrate` fits ``inertia,friction`` on the start of the trajectory and
compares on its held-out end (the torque model's hold-out: the last ``--holdout`` fraction of the
samples). The result folder is written as ``robotcal identify`` writes it; ``result.json`` adds a
``dynamics`` entry with the held-out torque RMS per joint (and the physically consistent fit's, with
``--physical``). The library is imported inside the functions, so that ``robotcal --help`` stays light.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from robotcal.apps._common import EXIT_NOT_CONVERGED, EXIT_OK, _check_out, _locked, _noted, _robot, _shown
from robotcal.apps._dynsim import (
    physical_xml,
    simulate_options,
    simulated,
    start_line,
    write_dynamics_report,
    write_physical,
)
from robotcal.apps._logoptions import log_options, read_log
from robotcal.core import DataError

if TYPE_CHECKING:
    from rich.console import Console

DEFAULT_HOLDOUT = 0.3
"""``--holdout``: the fraction of the trajectory, at its end, held out for the comparison."""


def add_dynamics(sub: Any, model_options: Callable[[Any], None], output_options: Callable[[Any, str], None]) -> None:
    """The ``dynamics`` subcommand and its options (``model_options``, ``output_options``: the parser's shared ones)."""
    dy = sub.add_parser(
        "dynamics",
        help="identify inertia and friction from a joint-torque log",
        description="Read and filter a joint-torque log, identify the robot's inertial parameters and joint "
        "friction (base parameters, two-step weighted least squares) on the start of the trajectory, compare "
        "the predicted torques on its held-out end, and write the result folder (as robotcal identify does) with "
        "its report; or, with --simulate, run the whole case on the model's simulated as-built twin.",
    )
    model_options(dy)
    src = dy.add_mutually_exclusive_group(required=True)
    src.add_argument("--data", metavar="LOG", help="torque log CSV (robotcal simulate --kind torque)")
    src.add_argument(
        "--simulate",
        action="store_true",
        help="run the whole case on the model's simulated as-built twin (inertials and friction drawn with --seed): "
        "design an excitation, simulate it and a held-out trajectory in MuJoCo, identify, validate",
    )
    dy.add_argument("--out", metavar="DIR", help="result folder to write (needed with --data)")
    dy.add_argument("--force", action="store_true", help="replace an existing result folder")
    dy.add_argument(
        "--holdout",
        type=float,
        default=DEFAULT_HOLDOUT,
        metavar="F",
        help="with --data: fraction of the trajectory, at its end, held out (default: %(default)g); --simulate "
        "holds out a second trajectory",
    )
    dy.add_argument(
        "--seed",
        type=int,
        default=0,
        metavar="S",
        help="seed of the result's accuracy map; with --simulate also of the twin, its logs and the design (default: 0)",
    )
    dy.add_argument(
        "--physical",
        action="store_true",
        help="also fit physically consistent parameters (every link a rigid body, friction >= 0) and compare them",
    )
    dy.add_argument(
        "--no-motor-terms",
        action="store_true",
        help="with a --coupling whose motor drives several joints: keep friction and rotor inertia per joint only "
        "(default: add that motor's Iam, fvm, fcm, acting at its own speed)",
    )
    simulate_options(dy)
    log_options(dy)
    output_options(dy, "print the summary as JSON")
    dy.set_defaults(func=_cmd_dynamics)


def _cmd_dynamics(args: argparse.Namespace, out: Console) -> int:
    if args.simulate:
        return simulated(args, out)
    if not 0 < args.holdout < 1:
        raise DataError(f"--holdout must be between 0 and 1 (a fraction of the trajectory), got {args.holdout:g}")
    if args.out is None:
        raise DataError("--out DIR is needed with --data: the result folder to write")
    _check_out(args.out, args.force)
    with _locked(args.out, args):
        c, summary = _dynamics(args, out)
    if args.json:
        print(json.dumps(summary, indent=2, allow_nan=False))
    elif not args.quiet:
        _print(out, summary, args.out)
    return EXIT_OK if c.result.converged and c.status != "implausible" else EXIT_NOT_CONVERGED


def _dynamics(args: argparse.Namespace, out: Console) -> tuple[Any, dict[str, Any]]:
    from robotcal.apps._progress import activity
    from robotcal.model import with_dynamics
    from robotcal.workflow import calibrate, dynamics_start, torque_errors

    with activity(out, f"identifying the dynamics of {args.model}", **_shown(args)):
        model = _robot(args)
        try:
            log = read_log(args, model, args.data)
            data = log.to_data()
            nominal, motors = _nominal(args, model, with_dynamics(model))
            spec = "inertia,friction" + (",motor" if motors.get("added") else "")
            c = calibrate(nominal, data, spec, holdout=args.holdout, seed=args.seed)
        except DataError as e:
            where = f"{args.data}: "
            raise DataError(str(e) if str(e).startswith(where) else where + str(e)) from None
        held = data.subset(c.poses.held_out)
        dyn: dict[str, Any] = {
            "held_out_samples": len(held),
            "held_out_from_s": float(held.time[0]) if held.time is not None else None,
            "start": dynamics_start(nominal),
        }
        dyn["calibrated"] = torque_errors(c.calibrated, held)
        if motors:
            dyn["motor_terms"] = motors | motor_checks(args, model, c.calibrated, data.subset(c.poses.used), held)
        ph = xml = None
        if args.physical:
            ph, xml, dyn["physical"] = _physical(nominal, data.subset(c.poses.used), c, held)
        dyn["filter"] = dict(log.meta.get("filter", {}))
        summary = _write(args, c, model, data, dyn)
        if ph is not None:
            write_physical(args.out, ph.model, xml)
        write_dynamics_report(args.out, summary)
    return c, summary


MOTOR_RULE = (
    "a motor that drives several joints (a row of --coupling's C with several non-zero entries) adds its rotor "
    "inertia Iam, viscous fvm and Coulomb fcm friction at its own speed (C qd)_m, reflected to the joints by C^T; "
    "the joints' fv, fc, Ia are then what acts at each joint's own speed besides that motor"
)
"""How ``robotcal dynamics`` adds the motor family, as stated in ``result.json``."""


def _nominal(args: argparse.Namespace, model: Any, nominal: Any) -> tuple[Any, dict[str, Any]]:
    """The estimator's start with the coupled motors' family (:func:`robotcal.model.with_motors`) when
    ``--coupling`` couples a motor to several joints, and what was added (empty when nothing)."""
    from robotcal.apps._torquesim import drive_options
    from robotcal.model import coupled_motors, with_motors
    from robotcal.workflow import file_coupling

    C = drive_options(args, model).coupling
    own = file_coupling(model, C if args.coupling is not None else None, "--coupling")  # an MJCF's tendons
    C = C if own is None else own
    motors = coupled_motors(C)
    if not motors:
        return nominal, {}
    names = list(model.joint_names)
    entry: dict[str, Any] = {
        "motors": [m + 1 for m in motors],
        "joints": {f"motor{m + 1}": [names[j] for j, v in enumerate(C[m]) if v != 0] for m in motors},
        "coupling": C.tolist(),
        "added": not args.no_motor_terms,
        "rule": MOTOR_RULE if not args.no_motor_terms else "not added: --no-motor-terms (friction per joint only)",
    }
    if own is not None:
        entry["source"] = "the model file's motor family (its fixed tendons)"
        entry["rule"] += "" if not args.no_motor_terms else "; the model's motor terms are held at its file's values"
    if args.no_motor_terms:
        return nominal, entry
    out = with_motors(nominal, C)
    entry["parameters"] = [p.name for p in out.family("motor").params(out)]
    return out, entry


EXTRAPOLATED_SHARE = 0.5
"""A coupled joint whose share of samples turning with its motor differs by more than this between the fit and
the held-out part is stated: the held-out error then measures an extrapolation of the split between the joint's
own friction and the motor's (``fc5`` and ``fcm6``)."""


def motor_checks(args: argparse.Namespace, model: Any, fitted: Any, fit: Any, held: Any) -> dict[str, Any]:
    """What a coupled drive's held-out comparison rests on: its errors per motor and its joints' regime.

    ``held_out_per_motor``: the held-out RMS of the motor torques :math:`K^{-T} \\tau` (N m at the motor:
    what the log's currents measure) and relative to their RMS; a coupled joint's torque is a sum of
    motors' torques (the TX40's ``tau5 = 45 tau_m5 + 32 tau_m6``), which may cancel where its relative
    error is large. ``turns_with_motor``: per coupled motor and joint, the share of the fitted and of the
    held-out samples in which the joint turns with the motor (:func:`robotcal.model.turns_with_motor`,
    outside ``--dead-band``); ``extrapolated`` names those whose shares differ by more than
    :data:`EXTRAPOLATED_SHARE`.
    """
    import numpy as np

    from robotcal.apps._torquesim import drive_options
    from robotcal.kinematics import joint_torques
    from robotcal.model import turns_with_motor

    drive = drive_options(args, model)
    meas = drive.motor_torques(held.tau)
    err = meas - drive.motor_torques(joint_torques(fitted, held.q, held.qd, held.qdd))
    rms, ref = np.sqrt(np.mean(err**2, axis=0)), np.sqrt(np.mean(meas**2, axis=0))
    names = list(model.joint_names)
    shares = {
        k: turns_with_motor(drive.coupling, d.qd, args.dead_band or 0.0) for k, d in (("fit", fit), ("held_out", held))
    }
    regime: dict[str, Any] = {}
    notes = []
    for m, joints in shares["fit"].items():
        regime[f"motor{m + 1}"] = {names[j]: {k: _finite(shares[k][m][j]) for k in shares} for j in joints}
        for j, a in joints.items():
            b = shares["held_out"][m][j]
            if abs(a - b) > EXTRAPOLATED_SHARE:  # False for NaN (a joint that never moved)
                notes.append(
                    f"{names[j]} turns with motor {m + 1} in {100 * a:.0f} % of the fitted samples and {100 * b:.0f} % "
                    "of the held-out ones: the held-out error extrapolates the split between its own friction and "
                    "the motor's"
                )
    per_motor = {
        "motors": [f"motor{m + 1}" for m in range(len(names))],
        "torque_rms_at_motor": [float(v) for v in rms],
        "relative_rms": [float(v) for v in rms / np.where(ref > 0, ref, 1.0)],
    }
    return {"held_out_per_motor": per_motor, "turns_with_motor": regime, "extrapolated": notes}


def _finite(v: float) -> float | None:
    return v if v == v else None  # NaN (never moved outside the dead band): null in result.json


def _physical(nominal: Any, fit: Any, c: Any, held: Any) -> tuple[Any, str | None, dict[str, Any]]:
    """The physically consistent fit on the fitted samples; its held-out errors, what bound and its files."""
    from robotcal.identification import physical_fit
    from robotcal.workflow import physical_entry, torque_errors

    ph = physical_fit(nominal, fit, c.result)
    xml, files, notes = physical_xml(ph.model)
    return ph, xml, {**physical_entry(ph, torque_errors(ph.model, held)), "files": files, "notes": notes}


def _write(args: argparse.Namespace, c: Any, model: Any, data: Any, dyn: dict[str, Any]) -> dict[str, Any]:
    from robotcal.workflow import write_bundle

    with _noted(args, "warning"):
        summary = write_bundle(
            c,
            args.out,
            data,
            force=args.force,
            sources={
                "model_source": str(args.model),
                "model_description": model.description,
                "model_warnings": args.model_warnings,
                "data": str(args.data),
                "dynamics": dyn,
            },
        )
    return summary


def _print(out: Console, summary: dict[str, Any], folder: str) -> None:
    dyn = summary["dynamics"]
    out.print(
        f"Identified inertia and friction of {summary.get('model', 'the robot')} from {summary['data']}; "
        f"held out: the last {dyn['held_out_samples']} samples"
    )
    out.print(
        f"Start: the model's link inertials; friction and motor terms {start_line(dyn['start'])}", highlight=False
    )
    mt = dyn.get("motor_terms")
    if mt:
        which = "; ".join(f"motor {m} turns with {', '.join(mt['joints'][f'motor{m}'])}" for m in mt["motors"])
        added = f"added {', '.join(mt['parameters'])} at the motor's speed" if mt["added"] else mt["rule"]
        out.print(f"Coupled wrist: {which}: {added}", highlight=False)
        pm = mt.get("held_out_per_motor")
        if pm:
            rows = ", ".join(
                f"{m} {a:.3g} N m ({100 * r:.2g} %)"
                for m, a, r in zip(pm["motors"], pm["torque_rms_at_motor"], pm["relative_rms"])
            )
            out.print(f"Held-out RMS per motor (the logged efforts, N m at the motor): {rows}", highlight=False)
        for note in mt.get("extrapolated", []):
            out.print(f"Note: {note}", highlight=False)
    for key in ("calibrated", "physical"):
        if key in dyn:
            e = dyn[key]
            rows = ", ".join(
                f"{j} {a:.3g} N m ({100 * r:.2g} %)" for j, a, r in zip(e["joints"], e["torque_rms"], e["relative_rms"])
            )
            out.print(f"Held-out torque RMS, {'plain' if key == 'calibrated' else 'physical'} fit: {rows}")
    if "physical" in dyn:
        bound = ", ".join(dyn["physical"]["active_constraints"]) or "none"
        ph = dyn["physical"]
        out.print(
            f"Physical fit: binding constraints {bound}; margin {ph['margin']:g} inside the rigid bodies; prior "
            f"weight {ph['regularisation']:g}, {ph['prior_rule']}; written as {', '.join(ph['files'])}",
            highlight=False,
        )
        for note in dyn["physical"]["notes"]:
            out.print(f"Note: {note}", highlight=False)
    out.print(f"Wrote {folder}: " + ", ".join(summary.get("files", []) + ["manifest.json"]), highlight=False)

"""``robotcal dynamics --simulate``: the whole dynamic identification case on a simulated as-built twin.

A thin layer over :func:`robotcal.workflow.simulated_dynamics`: the options make its
:class:`~robotcal.workflow.DynamicsPlan`, the case is printed (held-out torque errors, the physical
fit's constraints, the re-simulated MJCF, and the truth against the estimate as validation), and with
``--out`` written as a result folder (``result.json`` with its ``dynamics`` entry, the identified
models, ``physical.*`` with ``--physical``, ``report.html``). The library is imported inside the
functions, so that ``robotcal --help`` stays light.
"""

from __future__ import annotations

import argparse
import json
from typing import TYPE_CHECKING, Any

from robotcal.apps._common import (
    EXIT_NOT_CONVERGED,
    EXIT_OK,
    _check_number,
    _check_out,
    _locked,
    _noted,
    _robot,
    _shown,
)
from robotcal.core import DataError

if TYPE_CHECKING:
    from rich.console import Console

SIMULATE_DECIMATE = 25
"""``--decimate`` with ``--simulate`` when it is left at 1: the 1 kHz logs are fitted at 40 Hz, twice the 10 Hz
cut-off (:class:`robotcal.workflow.DynamicsPlan`)."""

_LOG_ONLY = ("effort_data", "sample_time", "time_tolerance", "log_angle_unit", "ratios", "gains",
             "signs", "offsets", "exclude", "trim", "rest_velocity")  # fmt: skip
"""Log options --simulate refuses; ``--coupling`` gives the twin a coupled motor (its tendon in MuJoCo)."""


def simulate_options(p: argparse.ArgumentParser) -> None:
    """The options of ``--simulate``: the twin's noise, the trajectories' length and harmonics, the design's budget."""
    g = p.add_argument_group("--simulate: the case on a simulated as-built twin")
    g.add_argument("--noise", type=float, default=0.2, metavar="NM", help="torque noise std, N m (default: 0.2)")
    g.add_argument(
        "--duration", type=float, default=10.0, metavar="T", help="s of the excitation and of the held-out trajectory"
    )
    g.add_argument("--harmonics", type=int, default=5, metavar="H", help="of both trajectories (default: 5)")
    g.add_argument(
        "--evaluations", type=int, default=300, metavar="E", help="regressor evaluations of the design (default: 300)"
    )


def _plan(args: argparse.Namespace, model: Any) -> Any:
    from robotcal.apps._torquesim import _coupling
    from robotcal.workflow import DynamicsPlan

    given = [f"--{k.replace('_', '-')}" for k in _LOG_ONLY if getattr(args, k, None) is not None]
    given += ["--effort"] if args.effort != "torque" else []
    given += ["--no-motor-terms"] if getattr(args, "no_motor_terms", False) else []
    given += ["--holdout"] if args.holdout != 0.3 else []  # the second trajectory is held out
    if given:
        raise DataError(f"{', '.join(given)} describe(s) a log read with --data; --simulate makes its own log")
    _check_number(args.duration, "--duration", "s")
    _check_number(args.noise, "--noise", "N m", zero=True)
    if args.evaluations < 0 or args.harmonics < 2:
        raise DataError(f"--evaluations must be >= 0 and --harmonics >= 2, got {args.evaluations}, {args.harmonics}")
    decimate = SIMULATE_DECIMATE if args.decimate == 1 else args.decimate
    band = {} if args.dead_band is None else {"dead_band": args.dead_band}  # filter_log names a bad one
    C = _coupling(args.coupling, model.n_joints)
    return DynamicsPlan(duration=args.duration, harmonics=args.harmonics, noise=args.noise, cutoff=args.cutoff,
                        decimate=decimate, design_evaluations=args.evaluations,
                        coupling=None if C is None else tuple(map(tuple, C.tolist())), **band)  # fmt: skip


def simulated(args: argparse.Namespace, out: Console) -> int:
    """Run ``--simulate``: the case, printed, and written to ``--out`` when given."""
    from robotcal.apps._progress import activity
    from robotcal.workflow import simulated_dynamics

    model = _robot(args)
    plan = _plan(args, model)
    if args.out is not None:
        _check_out(args.out, args.force)
    with activity(out, f"simulating and identifying the dynamics of {model.name}'s twin", **_shown(args)):
        case = simulated_dynamics(model, seed=args.seed, plan=plan, physical=args.physical)
        summary = case.to_dict()
        if args.out is not None:
            with _locked(args.out, args):
                summary = _write(args, case, model)
    if args.json:
        print(json.dumps(summary, indent=2, allow_nan=False))
    elif not args.quiet:
        _print(out, case, args.out, summary)
    c = case.calibration
    return EXIT_OK if c.result.converged and c.status != "implausible" else EXIT_NOT_CONVERGED


def _write(args: argparse.Namespace, case: Any, model: Any) -> dict[str, Any]:
    from robotcal.workflow import write_bundle

    dyn = case.to_dict()
    if case.physical is not None:
        xml, files, notes = physical_xml(case.physical.model)
        dyn["physical"] |= {"files": files, "notes": notes}
    with _noted(args, "warning"):
        summary = write_bundle(
            case.calibration, args.out, case.data, force=args.force,
            sources={"model_source": str(args.model), "model_description": model.description,
                     "model_warnings": args.model_warnings, "data": f"simulated as-built twin (seed {args.seed})",
                     "dynamics": dyn},
        )  # fmt: skip
    if case.physical is not None:
        write_physical(args.out, case.physical.model, xml)
        summary["files"] = [*summary.get("files", []), *files]
    write_dynamics_report(args.out, summary)
    return summary


def _rows(e: dict[str, Any], sigma: float) -> str:
    per = [f"{j} {a:.3g} N m" + (f" ({a / sigma:.2g} sigma)" if sigma else "") for j, a in zip(e["joints"], e["torque_rms"])]  # fmt: skip
    return ", ".join(per)


def _print(out: Console, case: Any, folder: str | None, summary: dict[str, Any]) -> None:
    from robotcal.workflow import dynamics_start

    d, plan = case.design, case.plan
    out.print(
        f"Simulated as-built twin of {case.calibration.model.name} (seed {case.seed}): inertials and friction drawn, "
        f"torque noise {plan.noise:g} N m; excitation of {plan.harmonics} harmonics over {plan.duration:g} s, base "
        f"regressor condition number {d.score:.4g} (best random start {d.start_score:.4g})",
        highlight=False,
    )
    out.print(f"Held out: a random Fourier trajectory of the same length and limits ({len(case.held)} samples)")
    out.print(
        f"Start: the model's link inertials; friction and motor terms {start_line(dynamics_start(case.calibration.model))}",
        highlight=False,
    )
    for key, label in (("calibrated", "plain fit"), ("physical", "physical fit"), ("resimulated", "MJCF re-simulated")):
        if key in case.errors:
            out.print(f"Held-out torque RMS, {label}: {_rows(case.errors[key], plan.noise)}", highlight=False)
    if case.physical is not None:
        bound = ", ".join(case.physical.active) or "none"
        ph = case.physical
        out.print(
            f"Physical fit: binding constraints {bound}; margin {ph.margin:g} inside the rigid bodies; prior weight "
            f"{ph.regularisation:g}, {ph.to_dict()['prior_rule']}",
            highlight=False,
        )
    for name, t in _tendons(case):
        out.print(f"Coupled motor {name} turns {', '.join(t)}: its rotor inertia and friction were identified at its "
                  "speed (the motor family) and are the MJCF's fixed tendon", highlight=False)  # fmt: skip
    v = case.validation
    fv = v["viscous_nm_s_per_rad"]
    out.print(
        "Validation against the truth (never given to the estimator): viscous friction truth "
        + ", ".join(f"{a:.3g}" for a in fv["truth"])
        + "; identified "
        + ", ".join(f"{a:.3g}" for a in fv["identified"])
        + " N m s/rad",
        highlight=False,
    )
    if "motor_terms" in v:
        mt = v["motor_terms"]
        out.print("Motor terms, truth / identified: " + ", ".join(f"{k} {a:.3g} / {mt['identified'][k]:.3g}"
                  for k, a in mt["truth"].items()), highlight=False)  # fmt: skip
    b = v["base_parameters"]
    out.print(
        f"Base parameters against the truth's combinations: {100 * b['within_2_std']:.3g} % within 2 standard errors "
        f"(at most {b['max_abs_z']:.3g}; 95 % for an exact model: MuJoCo's dry friction is not quite fc sign(qd), "
        f"least near rest, where the dead-band of {case.plan.dead_band:g} rad/s drops samples)",
        highlight=False,
    )
    for note in case.notes:
        out.print(f"Note: {note}", highlight=False)
    if folder is not None:
        out.print(f"Wrote {folder}: " + ", ".join(summary.get("files", []) + ["manifest.json"]), highlight=False)


def start_line(start: dict[str, Any]) -> str:
    """The console's words for :func:`robotcal.workflow.dynamics_start`'s entry: its rule and values."""
    vals = ", ".join(f"{k} {v:.4g}" for k, v in start["values"].items())
    return start["friction"] + (f": {vals}" if vals else "")


def _tendons(case: Any) -> list[tuple[str, list[str]]]:
    """The identified robot's coupled motors and the joints each turns."""
    from robotcal.io import motor_tendons

    return [(t["name"], [j for j, _ in t["joints"]]) for t in motor_tendons(case.calibration.calibrated)]


def write_dynamics_report(folder: str, summary: dict[str, Any]) -> None:
    """``report.html`` of the result folder (its dynamics sections: torques, residual spectrum, base parameters)."""
    from robotcal.report import write_report

    write_report(folder)
    summary["files"] = [*summary.get("files", []), "report.html"]


def physical_xml(model: Any) -> tuple[str | None, list[str], list[str]]:
    """The physically consistent robot's MJCF (compiled by MuJoCo as a check), the files it gives and the notes."""
    import warnings

    from robotcal.core import MissingExtraError, RobotcalWarning
    from robotcal.io import format_losses

    lost = [f"physical.xml: {x}; physical.yaml keeps them" for x in format_losses(model, "MJCF")]
    try:
        from robotcal.workflow import simulable_xml

        with warnings.catch_warnings():  # what it cannot hold is in the notes
            warnings.simplefilter("ignore", RobotcalWarning)
            return simulable_xml(model), ["physical.yaml", "physical.xml"], lost
    except (ImportError, MissingExtraError, ValueError) as e:  # no MuJoCo, or MuJoCo refuses the model
        why = " ".join(str(e).split())
        return None, ["physical.yaml"], [f"physical.xml is not written: MuJoCo says {why!r}"]


def write_physical(folder: str, model: Any, xml: str | None) -> None:
    """The physically consistent robot as ``physical.yaml`` (and ``physical.xml``, which MuJoCo compiled)."""
    from pathlib import Path

    import yaml

    from robotcal.io import model_to_dict, write_text_atomic

    write_text_atomic(Path(folder) / "physical.yaml", yaml.safe_dump(model_to_dict(model), sort_keys=False))
    if xml is not None:
        write_text_atomic(Path(folder) / "physical.xml", xml)

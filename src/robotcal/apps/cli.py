"""The ``robotcal`` command line.

Exit status: 0 on success, 1 when an identification did not converge or is implausible (a result
that must not be trusted), when ``--frame known`` data are plainly not in the base frame, or when
``validate`` finds the calibrated model significantly worse than the frames-only one; 2 on bad input
(the message names the problem on one line), 130 when interrupted (Ctrl-C) and 143 when terminated
(SIGTERM): no partial output is left (the console script is :func:`robotcal.apps._entry.main`, which
handles both signals from the start).
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from collections.abc import Iterator, Sequence
from contextlib import ExitStack, contextmanager
from typing import TYPE_CHECKING, Any, overload

from robotcal.apps._signals import EXIT_INTERRUPTED, EXIT_TERMINATED, Terminated, stopped  # noqa: F401
from robotcal.core._errors import DataError, ImplausibleError, RobotcalError
from robotcal.core._units import from_si, table_units

if TYPE_CHECKING:  # imported where used, so that `robotcal --help` stays light (bench/startup_bench.py)
    import numpy as np
    from rich.console import Console, JustifyMethod

EXIT_OK, EXIT_NOT_CONVERGED, EXIT_BAD_INPUT = 0, 1, 2

PARAMETER_FLAGS = {
    "base_link": "--base-link",
    "tip_link": "--tip-link",
    "tip_site": "--tip-site",
    "repair_inertia": "--repair-inertia",
    "parameters": "--params",
    "holdout": "--holdout",
    "folds": "--folds",
    "method": "--method",
    "loss": "--loss",
    "length_unit": "--length-unit",
    "angle_unit": "--angle-unit",
    "max_position": "--max-position",
    "joint_limits": "--joint-limits",
    "drop_invalid": "--drop-invalid",
    "noise_mm": "--noise-mm",
    "duration": "--duration",
    "sample_dt": "--sample-dt",
    "settle_time": "--settle-time",
    "kp": "--kp",
    "bandwidth": "--servo-bandwidth",
    "gravity_compensation": "--gravity-compensation",
    "prior": "--prior",
    "param_scales": "--param-scales",
    "frame": "--frame",
    "fallback": "--no-fallback",
    "accept_implausible": "--accept-implausible",
    "joints": "--joints",
    "force": "--force",
}
"""The library parameters that a command-line option sets, and that option: library errors name
the parameter (``holdout=``), and :func:`cli_message` shows the option (``--holdout``) instead."""

_PARAMETER_RX = re.compile(r"\b(" + "|".join(PARAMETER_FLAGS) + r")=(True\b|False\b|'[\w.+-]*'|\"[\w.+-]*\")?")


def cli_message(message: str) -> str:
    """A library message with the command line's words: ``holdout=`` becomes ``--holdout``.

    Only the keyword form is a parameter (a link named ``base_link`` stays). A value follows the
    option: ``length_unit='mm'`` becomes ``--length-unit mm``; ``repair_inertia=True`` a bare switch,
    and so does ``fallback=False`` (``--no-fallback``).
    """

    def flag(m: re.Match[str]) -> str:
        option, value = PARAMETER_FLAGS[m.group(1)], m.group(2)
        if value == "True" or (value == "False" and option.startswith("--no-")):
            return option
        if value == "False":  # no switch says it: the value stays, as it was
            return f"{option} False"
        if value:
            return f"{option} {value[1:-1]}"
        glued = m.end() == len(m.string) or m.string[m.end()] in " ,;)"
        return option if glued else option + " "

    return _PARAMETER_RX.sub(flag, message)


def figure(value: float) -> str:
    """A figure of a table: 4 significant digits, 3 in exponent form (``4.83e-13``), so a column stays narrow."""
    text = f"{value:.4g}"
    return f"{value:.3g}" if "e" in text else text


def print_figures(
    out: Console,
    title: str,
    header: Sequence[str],
    rows: Sequence[Sequence[str]],
    caption: str | None = None,
    justify: JustifyMethod = "right",
) -> None:
    """Print a table that never cuts a figure: each column is at least as wide as its longest word
    (a number, a unit, an interval's bound), and folds rather than cuts what is wider still.

    Rich shrinks the columns to the console's width by cutting their cells with an ellipsis
    (``2.286e-…``); here the cells wrap between words instead, and every number stays whole. A
    table wider than the console even so is printed whole (not cropped): the terminal wraps it.
    """
    from rich.table import Table

    t = Table(title=title, caption=caption)
    for i, name in enumerate(header):
        longest = max((len(w) for r in rows for w in str(r[i]).split()), default=1)
        t.add_column(name, justify=justify, overflow="fold", min_width=longest)
    for r in rows:
        t.add_row(*r)
    out.print(t, crop=False)


def _shown(args: argparse.Namespace) -> dict[str, bool]:
    """How a command shows its progress (:func:`~robotcal.apps._progress.activity`): not with --quiet,
    on the standard error with --json."""
    return {"quiet": bool(getattr(args, "quiet", False)), "json": bool(getattr(args, "json", False))}


def _warn(out: Console, text: str) -> None:
    """Print a warning of the library in the command line's words (``--params``, not ``parameters=``)."""
    from rich.markup import escape

    out.print(f"[yellow]warning:[/yellow] {escape(cli_message(text))}", highlight=False)


def _cmd_models(args: argparse.Namespace, out: Console) -> int:

    from robotcal.io._builtin import builtin_models, load_builtin

    rows: list[dict[str, Any]] = []
    for name in builtin_models():
        m = load_builtin(name)
        conv = sorted({j.convention for j in m.joints})
        rows.append(
            {
                "name": name,
                "joints": m.n_joints,
                "convention": ",".join(conv),
                "description": m.description.split(";")[0].split(". ")[0].strip() if m.description else "",
            }
        )
    if args.json:
        print(json.dumps(rows, indent=2))
        return EXIT_OK
    if args.quiet:  # the names only, one a line, for scripts
        for r in rows:
            print(r["name"])
        return EXIT_OK
    cells = [(r["name"], str(r["joints"]), r["convention"], r["description"]) for r in rows]
    print_figures(out, "Built-in models", ("name", "joints", "convention", "description"), cells, justify="left")
    return EXIT_OK


def _cmd_demo(args: argparse.Namespace, out: Console) -> int:
    from robotcal.apps._progress import activity
    from robotcal.apps.demo import run_paper_demo

    _robot(args, as_built=True)  # the same checks as every command: the demo needs an as-built section
    if args.repair_inertia:
        raise RobotcalError(
            "the demo simulates the file's own inertias; --repair-inertia applies to poses, simulate, "
            "identify and validate"
        )
    kwargs = dict(
        noise_mm=args.noise_mm,
        seed=args.seed,
        model=args.model,
        parameters=args.params,
        n_poses=args.poses,
        strict=args.strict,
    )
    with activity(out, f"demo of {args.model}", quiet=args.quiet, json=args.json) as tell:
        outcome = run_paper_demo(args.out, **kwargs, progress=tell)
    s = outcome.summary
    if args.json:
        print(json.dumps(s, indent=2))
    elif not args.quiet:
        _print_demo(s, [str(f) for f in outcome.files], out)
    return EXIT_OK if s["status"] == "converged" else EXIT_NOT_CONVERGED


def _print_demo(s: dict, files: list[str], out: Console) -> None:

    out.print(f"[bold]robotcal demo[/bold]: {s['model']}, noise {s['noise_mm']:g} mm per axis, seed {s['seed']}")
    m = s["measurement"]
    out.print(
        f"Measurement: MuJoCo {m['mujoco_version']}, {m['duration_s']:g} s at {m['timestep_s'] * 1e3:g} ms steps, "
        f"{m['samples']} samples; servo tracking error up to {m['tracking_error_max_mrad']:.1f} mrad "
        "(joint angles recorded from the simulator state)"
    )
    rows: list[tuple[str, ...]] = []
    for p in s["parameters"]:
        # lengths in m and mm, angles in deg and mdeg, gains in % and ppm: the units a user reads
        u, (u1, u2) = p["unit"], table_units(p["unit"])
        rows.append(
            (
                p["name"],
                f"{from_si(p['initial'], u, u1):.4f} {u1}",
                f"{from_si(p['identified'], u, u1):.6f} {u1}",
                f"{from_si(p['std'], u, u2):.3g} {u2}",
                f"{from_si(p['truth'], u, u1):.4f} {u1}",
                f"{from_si(p['error'], u, u2):+.3g} {u2}",
            )
        )
    title = (
        f"Identification: {s['status']} in {s['iterations']} iterations, "
        f"{s['poses']['count']} poses, condition number {s['condition_number']:.3g}"
    )
    print_figures(out, title, ("parameter", "initial", "identified", "std", "as-built", "error"), rows)
    rows = []  # the validation table
    for key, label in (("paper", "paper (fit poses from it)"), ("heldout", "held-out")):
        r = s["validation"]["trajectories"][key]
        keys = ("rms_before_mm", "rms_after_mm", "max_before_mm", "max_after_mm", "predicted_model_rms_mm")
        rows.append((label, *(figure(r[k]) for k in keys)))
    title = "Validation: tool position error, nominal model (before) vs identified (after)"
    print_figures(
        out, title, ("trajectory", "RMS before", "RMS after", "max before", "max after", "predicted* after"), rows
    )
    out.print("All figures in mm. *RMS error expected from the parameters' standard errors alone.")
    for w in s["warnings"]:
        _warn(out, w)
    if s["noise_mm"] > 0:
        out.print(
            f"Noise floor of the after-figures: RMS {s['validation']['noise_floor_rms_mm']:.3g} mm "
            "(measurement noise alone, for a perfect model)"
        )
    if s.get("pose_design"):
        _print_pose_design(s["pose_design"], out)
    out.print("Wrote " + ", ".join(files))


def _print_pose_design(pdz: dict, out: Console) -> None:
    rows = []
    for key, label in (("paper_poses", "paper (sine)"), ("designed_poses", "designed")):
        r = pdz[key]
        err = "-" if r["param_rms_error_mm"] is None else f"{r['param_rms_error_mm']:.3g}"
        rows.append((label, err, f"{r['holdout_rms_mm']:.3g}", f"{r['condition_number']:.3g}", f"{r['O1']:.3g}"))
    title = (
        f"Pose design: the paper's {pdz['paper_poses']['poses']} sine poses against "
        f"{pdz['designed_poses']['poses']} designed poses (O1, DETMAX), {pdz['noise_mm']:g} mm noise"
    )
    print_figures(out, title, ("poses", "param RMS error [mm]", "held-out RMS [mm]", "condition number", "O1"), rows)


def _cmd_poses(args: argparse.Namespace, out: Console) -> int:
    from robotcal.apps._progress import activity
    from robotcal.design._poses import candidate_poses, design_poses
    from robotcal.io._datafiles import write_poses

    model = _with_marker(_robot(args, kinematic=True), args.marker)  # design for the point the device will measure
    with activity(out, f"designing {args.count} poses from {args.candidates} candidates", **_shown(args)):
        pool = candidate_poses(model, args.candidates, seed=args.seed)
        plan = design_poses(
            model, pool, args.count, args.params, criterion=args.criterion, use_orientation=args.orientation
        )
    meta = (
        f"robotcal poses: model={model.name} count={args.count} criterion={args.criterion} "
        f"value={plan.value:.6g} candidates={args.candidates} seed={args.seed} params={args.params}"
        + (f" marker={args.marker}" if args.marker else "")
    )
    write_poses(args.out, plan.q, model, angle_unit=args.angle_unit, comment=meta)
    summary = {"out": str(args.out), **plan.to_dict()}
    if args.json:
        print(json.dumps(summary, indent=2))
    elif not args.quiet:
        obs = ", ".join(f"{k} {v:.4g}" for k, v in plan.observability.items())
        out.print(
            f"Designed {args.count} poses of {model.name} from {args.candidates} candidates "
            f"({len(plan.names)} identifiable parameters): {args.criterion} = {plan.value:.4g} "
            f"(greedy {plan.greedy_value:.4g}, {plan.swaps} exchanges in {plan.passes} passes)"
        )
        out.print(f"Observability: {obs}")
        if plan.unidentifiable:
            out.print(f"[yellow]warning:[/yellow] no poses of this pool determine: {', '.join(plan.unidentifiable)}")
        out.print(f"Wrote {args.out}")
    return EXIT_OK


@overload
def _floats(text: str, n: int, what: str) -> np.ndarray: ...
@overload
def _floats(text: str | None, n: int, what: str) -> np.ndarray | None: ...
def _floats(text: str | None, n: int, what: str) -> np.ndarray | None:
    import numpy as np

    from robotcal.core._errors import DataError

    if text is None:
        return None
    try:
        vals = np.array([float(v) for v in text.split(",")])
    except ValueError:
        raise DataError(f"{what}: expected {n} comma-separated numbers, got {text!r}") from None
    if vals.shape != (n,) or not np.all(np.isfinite(vals)):
        raise DataError(f"{what}: expected {n} comma-separated finite numbers, got {text!r}")
    return vals


def _check_number(value: float, flag: str, unit: str, *, zero: bool = False) -> None:
    """Refuse NaN, infinities and values <= 0 (< 0 with ``zero``) of a numeric option, naming it."""
    import numpy as np

    from robotcal.core._errors import DataError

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


def _names(text: str | None) -> list[str] | None:
    return None if text is None else [t.strip() for t in text.split(",") if t.strip()]


def _robot(args: argparse.Namespace, as_built: bool = False, kinematic: bool = False):
    """The model of the shared robot options (``_model_options``); chain errors name the options.

    ``kinematic``: the command uses the kinematics only, so invalid inertias are warnings. The
    reader's warnings and notes (the chain chosen) are printed with the command line's words.
    """
    import warnings

    from rich.console import Console
    from rich.markup import escape

    from robotcal.core._errors import RobotcalNote, RobotcalWarning
    from robotcal.io._loading import load_robot

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", RobotcalWarning)
        model = load_robot(
            args.model,
            base_link=args.base_link,
            tip_link=args.tip_link,
            tip_site=args.tip_site,
            as_built=as_built,
            repair_inertia=args.repair_inertia,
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
    from robotcal.io._datafiles import read_measurements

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


KINDS = ("point", "plane", "distance")


def _kinds(args: argparse.Namespace) -> list[str]:
    """The measurement kinds of ``simulate --kind`` (a comma list of point, plane, distance)."""
    kinds = _names(args.kind) or []
    bad = [k for k in kinds if k not in KINDS]
    if bad or not kinds or len(set(kinds)) != len(kinds):
        raise DataError(f"--kind must list some of {', '.join(KINDS)} once each, got {args.kind!r}")
    if "point" not in kinds:
        given = [
            f
            for f, v in (
                ("--poses", args.poses),
                ("--random", args.random),
                ("--orientation", args.orientation),
                ("--device-frame", args.device_frame),
            )
            if v
        ]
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
    if args.poses is None and args.random is None and args.sample_dt > args.duration:
        raise DataError(f"--sample-dt {args.sample_dt:g} s is longer than --duration {args.duration:g} s")
    return _kinds(args)


def _simulated_robot(args: argparse.Namespace, error_seed: int):
    """The nominal model of --model and the simulated truth (--errors drawn from ``error_seed``, --marker)."""
    import numpy as np

    from robotcal.core._errors import ModelError
    from robotcal.simulation._as_built import as_built_values

    try:
        model = _robot(args, as_built=args.as_built)
    except ModelError as e:
        if args.as_built and "no 'as_built' section" in str(e):
            raise ModelError(
                f"{e}; a --truth file is the simulated robot itself: simulate it with --model FILE, without --as-built"
            ) from None
        raise
    truth = model
    gains = args.gain_errors
    if gains is not None and not (np.isfinite(gains) and 0 <= gains <= MAX_GAIN_PPM):
        raise DataError(f"--gain-errors must be between 0 and {MAX_GAIN_PPM:g} (ppm), got {gains:g}")
    if args.errors or gains is not None:
        mm, mrad = _floats(args.errors, 2, "--errors") if args.errors else (0.0, 0.0)
        if not (0 <= mm <= MAX_ERRORS and 0 <= mrad <= MAX_ERRORS):
            raise DataError(
                f"--errors {args.errors}: the standard deviations of the as-built errors must be between 0 and "
                f"{MAX_ERRORS:g} (mm, mrad)"
            )
        rng = np.random.default_rng(np.random.SeedSequence(error_seed).spawn(2)[1])
        # the gains are drawn after the geometry: without --gain-errors, every seed gives the arm it always did
        gain_std = None if gains is None else gains * 1e-6
        truth = model.with_parameters(as_built_values(model, rng, mm * 1e-3, mrad * 1e-3, gain_std=gain_std))
    return model, _with_marker(truth, args.marker)


def _simulate_points(args: argparse.Namespace, model, sim, warnings: list[str], noise_seed: int):
    """The point measurements of ``simulate`` (poses, random poses or a trajectory), in the device frame."""
    from dataclasses import replace

    import numpy as np

    from robotcal.core._errors import SimulationError
    from robotcal.core._transforms import xyz_rpy_to_matrix
    from robotcal.io._datafiles import read_poses
    from robotcal.simulation._mujoco import SettleError, SineTrajectory

    q = None
    try:
        if args.poses is not None:
            q = read_poses(args.poses, model, joint_limits=args.joint_limits, warnings=warnings)
            data = sim.settle(q)
        elif args.random is not None:
            from robotcal.design._poses import candidate_poses

            q = candidate_poses(model, args.random, seed=args.seed)
            data = sim.settle(q)
        else:
            from robotcal.apps.demo import heldout_trajectory  # (the demo imports the plotting: only here)

            traj = {"paper": SineTrajectory.paper(model.n_joints), "heldout": heldout_trajectory(model.n_joints)}
            data = sim.run(traj[args.trajectory], args.duration, args.sample_dt)
    except SettleError as e:
        assert q is not None
        where = f"pose {e.pose + 1} of {len(q)}" + (f" in {args.poses}" if args.poses is not None else " (--random)")
        raise SimulationError(
            f"{where} (q = [{', '.join(f'{v:.4g}' for v in q[e.pose])}]) {e.detail}; {_hint(sim)}"
        ) from None
    device = _floats(args.device_frame, 6, "--device-frame")
    if device is not None:  # the device's pose in the world: express what it measures in its frame
        D = xyz_rpy_to_matrix(device[:3], np.radians(device[3:]))
        Dinv = np.linalg.inv(D)
        data = replace(
            data,
            position=data.position @ Dinv[:3, :3].T + Dinv[:3, 3],
            orientation=None if data.orientation is None else Dinv[:3, :3] @ data.orientation,
        )
    if not args.orientation:  # the device measures positions only: record nothing else
        data = replace(data, orientation=None)
    if args.noise_mm or args.joint_noise_mrad or args.noise_mrad:
        data = data.with_noise(
            args.noise_mm * 1e-3,
            args.joint_noise_mrad * 1e-3,
            orientation_sigma=args.noise_mrad * 1e-3,
            seed=np.random.SeedSequence(noise_seed).spawn(2)[0],
        )
    return data, device


def _hint(sim) -> str:
    hint = "raise --settle-time, --servo-bandwidth or --kp"
    return hint + ("" if sim.gravity_compensation else ", or give --gravity-compensation on")


def _simulate_sets(args: argparse.Namespace, kinds: list[str], model, sim, noise_seed: int) -> tuple[list, dict]:
    """The plane contacts and ball-bar distances of ``simulate``, and their set-up (truth)."""
    import numpy as np

    from robotcal.core._errors import SimulationError
    from robotcal.design._poses import candidate_poses
    from robotcal.simulation._contacts import (
        bar_poses,
        contact_starts,
        plane_setup,
        simulate_distances,
        touch_planes,
    )
    from robotcal.simulation._mujoco import SettleError

    blocks: list[Any] = []
    setup: dict[str, Any] = {}
    seeds = np.random.SeedSequence(noise_seed).spawn(4)
    noise, joint_noise = args.noise_mm * 1e-3, args.joint_noise_mrad * 1e-3
    try:
        if "plane" in kinds:
            cand = candidate_poses(model, max(200, 10 * args.planes * args.contacts), seed=args.seed + 1)
            planes = plane_setup(model, cand, args.planes, seed=args.seed)
            starts, which = contact_starts(model, cand, planes, args.contacts)
            contacts, info = touch_planes(
                sim, model, planes, starts, which, noise=noise, joint_noise=joint_noise, seed=seeds[2]
            )
            blocks.append(contacts)
            setup.update(planes=[p.to_dict() for p in planes], touch=info)
        if "distance" in kinds:
            cand = candidate_poses(model, max(100, 6 * args.pairs), seed=args.seed + 2)
            poses, pairs = bar_poses(model, cand, args.pairs, args.bar_length)
            blocks.append(simulate_distances(sim, poses, pairs, noise=noise, joint_noise=joint_noise, seed=seeds[3]))
            setup.update(bar_length_m=args.bar_length, pairs=args.pairs)
    except SettleError as e:
        raise SimulationError(f"--kind {args.kind}: a pose {e.detail}; {_hint(sim)}") from None
    return blocks, setup


def _cmd_simulate(args: argparse.Namespace, out: Console) -> int:
    from robotcal.io._files import check_output_file

    error_seed = args.seed if args.error_seed is None else args.error_seed
    noise_seed = args.seed if args.noise_seed is None else args.noise_seed
    kinds = _simulate_checks(args)
    outputs = [p for p in (args.out, args.truth) if p]
    for path in outputs:  # before any work: every output can be written
        check_output_file(path)
    with ExitStack() as stack:  # and no other run writes them meanwhile
        for path in outputs:
            stack.enter_context(_locked(path, args))
        return _simulate(args, out, kinds, error_seed, noise_seed)


def _simulate(args: argparse.Namespace, out: Console, kinds: list[str], error_seed: int, noise_seed: int) -> int:
    from robotcal.apps._progress import activity
    from robotcal.io._mjcf_writer import ServoSettings
    from robotcal.simulation._mujoco import Simulator

    model, truth = _simulated_robot(args, error_seed)
    gravcomp = {"auto": None, "on": True, "off": False}[args.gravity_compensation]
    warnings: list[str] = []
    sim = Simulator(
        truth,
        servo=ServoSettings(kp=args.kp, bandwidth=args.servo_bandwidth, gravity_compensation=gravcomp),
        settle_time=args.settle_time,
    )
    blocks, device = [], None
    with activity(out, f"simulating {model.name} in MuJoCo", **_shown(args)):
        if "point" in kinds:
            points, device = _simulate_points(args, model, sim, warnings, noise_seed)
            blocks.append(points)
        sets, setup = _simulate_sets(args, kinds, model, sim, noise_seed)
        blocks += sets
    measured = (["position", "orientation"] if args.orientation else ["position"]) if "point" in kinds else []
    meta = {
        "device": "mujoco" + ("" if device is None else f" seen from device frame {device.tolist()}"),
        "measured": measured + [{"plane": "plane contacts", "distance": "distances"}[k] for k in kinds if k != "point"],
        "date": _now(),
        "seed": args.seed,
        "error_seed": error_seed,
        "noise_seed": noise_seed,
        "noise_mm": args.noise_mm,
        "noise_mrad": args.noise_mrad,
        "joint_noise_mrad": args.joint_noise_mrad,
    }
    _write_simulated(args, blocks, model, truth, meta, setup)
    _print_simulated(args, blocks, model, meta, warnings, out)
    return EXIT_OK


def _write_simulated(args: argparse.Namespace, blocks: list, model, truth, meta: dict, setup: dict) -> None:
    """The measurement file (CSV or native) and the --truth file: the robot, and the set-up as a comment."""
    import yaml

    from robotcal.io._datafiles import write_csv, write_native
    from robotcal.io._files import write_text_atomic
    from robotcal.io._yaml import model_to_dict

    data = blocks[0] if len(blocks) == 1 else blocks
    if str(args.out).lower().endswith(".csv"):
        write_csv(args.out, data, model, length_unit=args.length_unit or "m", angle_unit=args.angle_unit or "rad")
    else:
        write_native(args.out, data, model, **meta)
    if args.truth:
        head = ""
        if setup:  # a YAML comment: the file stays a robot description that --model reads
            head = f"{SETUP_COMMENT} {json.dumps(setup, allow_nan=False)}\n"
        write_text_atomic(args.truth, head + yaml.safe_dump(model_to_dict(truth), sort_keys=False))


SETUP_COMMENT = "# robotcal simulate set-up (truth; never read by the estimator):"
"""The first line of a --truth file of plane or distance measurements, followed by the set-up as JSON."""


def _print_simulated(
    args: argparse.Namespace, blocks: list, model, meta: dict, warnings: list[str], out: Console
) -> None:

    from robotcal.io._datafiles import _BLOCK_NAME

    counts = {_BLOCK_NAME[type(b)]: len(b) for b in blocks}
    if args.json:
        servo = next((b.meta.get("servo") for b in blocks if "servo" in b.meta), None)
        summary = {"out": str(args.out), "poses": len(blocks[0]), "blocks": counts, **meta, "servo": servo}
        print(json.dumps({**summary, "warnings": warnings}, indent=2))
    elif not args.quiet:
        for w in warnings:
            _warn(out, w)
        what = {"points": "poses", "planes": "plane contacts", "distances": "distances"}
        listing = " and ".join(f"{n} {what[k]}" for k, n in counts.items())
        out.print(
            f"Wrote {listing} of {model.name}"
            + (
                f" ({' and '.join(m for m in meta['measured'] if m in ('position', 'orientation'))})"
                if "points" in counts
                else ""
            )
            + f" to {args.out}"
            + (f"; truth in {args.truth}" if args.truth else "")
        )


def _now() -> str:
    import datetime

    return datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")


def _check_out(path, force: bool) -> None:
    """Refuse an unusable --out before any work is done (the library checks again under its lock)."""
    from robotcal.io._files import check_output_folder

    check_output_folder(path, force)


@contextmanager
def _locked(path, args: argparse.Namespace) -> Iterator[None]:
    """Hold the lock of an output folder for the whole command: a second run into it is refused at once.

    What the lock's clean-up did (a temporary sibling of an interrupted run removed) is a note.
    """
    from robotcal.io._files import folder_lock

    with ExitStack() as stack:
        with _noted(args, "note"):
            stack.enter_context(folder_lock(path))
        yield


@contextmanager
def _noted(args: argparse.Namespace, word: str) -> Iterator[None]:
    """The library's RobotcalWarnings inside the block, as one ``robotcal: WORD: ...`` line each on stderr."""
    import warnings

    from robotcal.core._errors import RobotcalWarning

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


def _print_dropped(report, out: Console) -> None:
    from rich.markup import escape

    for d in report.dropped:
        out.print(f"[yellow]dropped[/yellow] row {d['row']}: {escape(cli_message(d['reason']))}", highlight=False)


def _prior_options(args: argparse.Namespace, model) -> dict:
    """``prior=`` and ``param_scales=`` of ``--prior`` and ``--param-scales`` (parsed against ``model``)."""
    from robotcal.identification import parse_param_scales
    from robotcal.params import ParameterSpace

    scales = parse_param_scales(args.param_scales, ParameterSpace.from_model(model)) if args.param_scales else None
    return {"prior": args.prior, "param_scales": scales}


def _cmd_identify(args: argparse.Namespace, out: Console) -> int:
    _check_out(args.out, args.force)
    with _locked(args.out, args):
        return _identify(args, out)


def _identify(args: argparse.Namespace, out: Console) -> int:
    from pathlib import Path

    from robotcal.apps._progress import activity
    from robotcal.workflow._bundle import write_bundle
    from robotcal.workflow._calibrate import calibrate

    opts = dict(method=args.method, loss=args.loss, unidentifiable="error" if args.strict else "reduce")
    with activity(out, f"calibrating {Path(str(args.model)).stem}", bar=True, **_shown(args)) as tell:
        tell("reading the robot and the data")  # a large description or file takes a while too
        model = _robot(args, kinematic=True)
        data, report = _read(args, model)
        opts |= _prior_options(args, model)
        if not (args.quiet or args.json):
            _print_dropped(report, out)

        def progress(done: int, total: int, what: str) -> None:
            tell(what, done, total)

        try:
            c = calibrate(
                model,
                data,
                args.params,
                holdout=args.holdout,
                folds=args.folds,
                seed=args.seed,
                frame=args.frame,
                fallback=not args.no_fallback,
                progress=progress,
                accept_implausible=args.accept_implausible,
                **opts,
            )
        except ImplausibleError as e:
            raise ImplausibleError(
                f"{args.data}: {e}; nothing was written (--accept-implausible writes it, marked implausible)"
            ) from None
        except DataError as e:
            where = f"{args.data}: "
            raise DataError(str(e) if str(e).startswith(where) else where + str(e)) from None
        tell("writing the result folder")
        points = data  # the bundle takes a trajectory's plots from its first block of points
        with _noted(args, "warning"):  # what the writing had to say (a folder that could not be synced)
            summary = write_bundle(
                c,
                args.out,
                points,  # a trajectory's plots
                force=args.force,
                sources={
                    "read": report.to_dict(),
                    "model_source": str(args.model),
                    "model_description": model.description,
                    "model_warnings": args.model_warnings,
                    "data": str(args.data),
                },
            )
    if args.json:
        print(json.dumps(summary, indent=2, allow_nan=False))
    elif not args.quiet:
        _print_identify(summary, out)
        out.print(f"Wrote {args.out}: " + ", ".join(summary["files"] + ["manifest.json"]), highlight=False)
    if c.frame_failed:  # the data are plainly not in the base frame: the result says so, and so does the exit
        print(f"robotcal: error: {cli_message(c.frame['check']['message'])}", file=sys.stderr)
        return EXIT_NOT_CONVERGED
    return EXIT_OK if c.result.converged and c.status != "implausible" else EXIT_NOT_CONVERGED


def _cmd_report(args: argparse.Namespace, out: Console) -> int:
    from robotcal.apps._progress import activity
    from robotcal.report._html import write_report

    with activity(out, "writing the report", **_shown(args)), _noted(args, "note"):
        path = write_report(args.result)
    if args.json:
        print(json.dumps({"report": str(path)}))
    elif not args.quiet:
        out.print(f"Wrote {path}")
    return EXIT_OK


BEFORE_AFTER = "before: the nominal robot with its frames fitted; after: the calibrated robot"
"""The caption of every before/after table (its rows say only "before" and "after", to keep it narrow)."""

_ROW_WORDS = {"point": "poses", "pose": "poses", "distance": "pairs", "plane": "contacts"}


def _print_comparison(c: dict, title: str, out: Console) -> None:
    from robotcal.validation._compare import NO_INTERVAL, VERDICTS, format_interval

    rows = []
    for label, key in (("before", "before_mm"), ("after", "after_mm")):
        v = c[key]
        rms = (figure(v["mean"]), figure(v["rms"]), format_interval(v.get("rms_ci95"), empty=NO_INTERVAL))
        rows.append((label, *rms, *(figure(v[k]) for k in ("std", "max", "p95"))))
    header = ("", "mean", "RMS", "RMS 95 % interval", "std", "max", "p95")
    print_figures(out, title, header, rows, BEFORE_AFTER)
    d = c["difference_mm"]
    out.print(
        f"RMS after minus before: {d['rms']:+.4g} mm"
        + ("" if d["ci95"] is None else f", 95 % interval [{d['ci95'][0]:+.4g}, {d['ci95'][1]:+.4g}] mm")
        + f" (paired over the same {c['poses']} {_ROW_WORDS.get(c.get('kind', 'point'), 'poses')}): {VERDICTS.get(c['verdict'], c['verdict'])}",
        highlight=False,
    )


BLOCK_ERRORS = {
    "point": ("Position error", "poses"),
    "pose": ("Position error", "poses"),
    "distance": ("Distance error", "pairs"),
    "plane": ("Distance from the fitted plane", "contacts"),
}
"""What the statistics of each kind of block measure, and what its rows are."""
BLOCK_ROWS = {"points": "points", "planes": "plane contacts", "distances": "distances"}
"""The rows of each block of a file (ReadReport.blocks)."""


def _block_title(c: dict, which: str) -> str:
    """``Distance error on 12 held-out pairs``: the title of one block's comparison."""
    what, rows = BLOCK_ERRORS.get(c.get("kind", "point"), ("Error", "rows"))
    return f"{what} on {c['poses']} {which} {rows}"


def _print_identify(s: dict, out: Console) -> None:
    from rich.markup import escape

    from robotcal.validation._compare import describe_noise

    h = s["holdout"]
    sig = describe_noise(s["noise_sigmas"])
    read = s.get("read") or {}
    out.print(
        f"[bold]{s['model']}[/bold]: {s['status']} in {s['iterations']} iterations; {len(s['parameters'])} parameters "
        f"identified ({s['parameters_asked']}), {len(s['unidentifiable'])} held at nominal; "
        + (
            f"{read.get('used', len(s['poses']['used']) + len(s['poses']['held_out']))} poses read, "
            if not read.get("blocks")
            else f"{', '.join(f'{n} {BLOCK_ROWS[k]}' for k, n in read['blocks'].items())} read, "
        )
        + f"{len(s['poses']['dropped'])} dropped"
        + (
            f", {len(read['missing_markers'])} marker readings missing (empty cells)"
            if read.get("missing_markers")
            else ""
        )
    )
    out.print(f"Fitted: {' and '.join(s['quantities'])} (noise level {sig})", highlight=False)
    if s.get("prior"):
        out.print(f"Prior: {escape(s['prior'].get('summary', s['prior']['rule']))}", highlight=False)
    if h["method"] == "none":
        f = s["fit_residuals"]
        title = f"Fit residuals of the {f['count']} fitted poses (no poses held out: not an accuracy figure), mm"
        keys = ("mean", "rms", "std", "max", "p95")
        rows = [
            (label, *(figure(f[key][k]) for k in keys))
            for label, key in (("before", "before_mm"), ("after", "after_mm"))
        ]
        print_figures(out, title, ("", "mean", "RMS", "std", "max", "p95"), rows, BEFORE_AFTER)
    else:
        for b in h.get("blocks") or [h]:  # one table per block of a mixed set
            _print_comparison(b, f"{_block_title(b, 'held-out')} ({h['method']}), mm", out)
    _print_frame(s, out)
    for w in s["warnings"][len(s.get("model_warnings") or []) :]:  # the robot reader's were printed as it read
        _warn(out, w)


def _print_frame(s: dict, out: Console) -> None:
    """The frame rule, the frames-only model against the nominal one, and which model was written (and why)."""
    from rich.markup import escape

    from robotcal.validation._compare import VERDICTS, format_interval

    rule = s.get("frame") or {"rule": "fit"}
    out.print(f"Frame: --frame {rule['rule']} ({escape(cli_message(rule.get('meaning', '')))})", highlight=False)
    c = rule.get("frames_vs_nominal")
    if c:
        d = c["difference_mm"]
        out.print(
            f"Frames-only against the nominal model ({c['nominal']}) on the held-out poses: "
            f"{c['after_mm']['rms']:.4g} mm against {c['before_mm']['rms']:.4g} mm RMS, difference {d['rms']:+.4g} mm"
            + ("" if d["ci95"] is None else f", 95 % interval {format_interval(d['ci95'], '+.4g')} mm")
            + f": {VERDICTS.get(c['verdict'], c['verdict'])}",
            highlight=False,
        )
    w = s.get("model_written") or {}
    if w:
        hint = "; pass --no-fallback to write the calibrated model anyway" if w["model"] == "frames-only" else ""
        out.print(f"Model written: {w['model']}: {escape(cli_message(w['reason']))}{hint}", highlight=False)


def _cmd_validate(args: argparse.Namespace, out: Console) -> int:
    from pathlib import Path

    from robotcal.io._files import check_derived_file
    from robotcal.workflow._bundle import read_bundle

    read_bundle(args.result)  # a folder that is no result is refused before a lock is taken
    target = Path(args.out or args.result)
    check_derived_file(target, "validation.json")
    with _locked(target, args):
        check_derived_file(target, "validation.json")  # again, under the lock
        return _validate(args, out, target)


def _validate(args: argparse.Namespace, out: Console, target) -> int:
    from pathlib import Path

    from robotcal.apps._progress import activity
    from robotcal.io._files import write_json_atomic
    from robotcal.workflow._bundle import read_bundle
    from robotcal.workflow._validate import validate

    rdir = Path(args.result)
    bundle = read_bundle(rdir)
    calibrated = bundle.calibrated
    if args.model is not None:  # the same robot options as identify: check that they name the calibrated chain
        chosen = _robot(args, kinematic=True)
        if [j.name for j in chosen.joints] != [j.name for j in calibrated.joints]:
            from robotcal.core._errors import ModelError

            raise ModelError(
                f"--model {args.model}: its chain ({', '.join(j.name for j in chosen.joints)}) is not the "
                f"calibrated one in {rdir} ({', '.join(j.name for j in calibrated.joints)}); pass the same "
                "--base-link/--tip-link as to identify"
            )
    data, report = _read(args, calibrated)
    quiet = args.quiet or args.json
    if not quiet:
        _print_dropped(report, out)
    try:
        with activity(out, f"validating {rdir}", **_shown(args)):
            checked = validate(bundle, data, frame=args.frame)
    except DataError as e:  # what the data cannot do (relative distances, collinear points): name the file
        raise DataError(f"{args.data}: {e}") from None
    blocks = checked["blocks"]
    cmp = blocks[0]  # the first block's figures at the top, as for a points file; each block in "blocks"
    warnings = list(report.warnings) + checked["warnings"]  # what the reader accepted, first
    worse = checked["worse_than_before"]
    res = {
        "result": str(rdir),
        "result_sha256": bundle.result_id,
        "data": str(args.data),
        **{k: v for k, v in cmp.items() if k != "kind"},
        **({"blocks": blocks} if len(blocks) > 1 or cmp["kind"] != "point" else {}),
        "worse_than_before": bool(worse),
        "frame": checked["frame"],
        "warnings": warnings,
        "read": report.to_dict(),
    }
    write_json_atomic(target / "validation.json", res)
    if args.json:
        print(json.dumps(res, indent=2))
    elif not args.quiet:
        for b in blocks:
            _print_comparison(b, f"{_block_title(b, 'validation')} of {args.data}, mm", out)
        f = checked["frame"]
        out.print(
            f"Frame: --frame {f['rule']} ({f['meaning']}; the result's rule: --frame {f['result_rule']})",
            highlight=False,
        )
        for w in warnings:
            _warn(out, w)
        out.print(f"Wrote {target / 'validation.json'}", highlight=False)
    return EXIT_NOT_CONVERGED if any(b["verdict"] == "worse" for b in blocks) else EXIT_OK


def _data_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("measurement file")
    g.add_argument("--data", required=True, metavar="FILE", help="measurements: CSV (one row per pose) or native .npz")
    g.add_argument(
        "--joints", metavar="A,B,...", help="CSV columns of the joint values (default: joint names, else q1..qn)"
    )
    g.add_argument(
        "--position",
        metavar="X,Y,Z",
        help="CSV columns of the measured point, 3 per marker (default: x,y,z, or x1,y1,z1,x2,... for several markers)",
    )
    g.add_argument(
        "--orientation", metavar="COLS", help="CSV columns of the orientation: qw,qx,qy,qz or roll,pitch,yaw"
    )
    g.add_argument(
        "--length-unit",
        choices=["m", "mm", "cm"],
        help="unit of lengths in the CSV (default: a '# units:' line, else m)",
    )
    g.add_argument(
        "--angle-unit", choices=["rad", "deg"], help="unit of angles in the CSV (default: a '# units:' line, else rad)"
    )
    g.add_argument("--drop-invalid", action="store_true", help="drop and list invalid rows instead of failing (exit 2)")
    _joint_limits_option(g)
    g.add_argument(
        "--max-position",
        type=float,
        default=20.0,
        metavar="M",
        help="positions beyond this, m, are taken for millimetres and refused; raise it for a larger "
        "set-up (default: 20)",
    )


def _joint_limits_option(g) -> None:
    g.add_argument(
        "--joint-limits",
        default="warn",
        choices=["warn", "strict", "ignore"],
        help="joint values beyond a limit: warn accepts and lists those within 1 mrad (revolute) or "
        "0.5 mm (prismatic) and refuses the rest; strict refuses any; ignore does not check "
        "(default: warn)",
    )


def _model_options(
    p: argparse.ArgumentParser,
    required: bool = True,
    default: str | None = None,
    model_help: str = "built-in name, YAML description, URDF or MJCF (.xml)",
) -> None:
    """The robot options shared by every command that takes --model (see robotcal.io._loading.load_robot)."""
    g = p.add_argument_group("robot")
    g.add_argument(
        "--model",
        required=required and default is None,
        default=default,
        metavar="M",
        help=model_help + (" (default: %(default)s)" if default else ""),
    )
    g.add_argument("--base-link", metavar="B", help="URDF: first link of the chain (default: the root)")
    g.add_argument(
        "--tip-link",
        metavar="T",
        help="URDF: last link of the chain; MJCF: tip body (default: the chain the file implies: "
        "tool0, or its only arm with a gripper or other short side branches left out; a note says which)",
    )
    g.add_argument("--tip-site", metavar="S", help="MJCF: site whose frame is the tool frame")
    g.add_argument(
        "--repair-inertia",
        action="store_true",
        help="make physically invalid link inertias consistent (with a warning naming the link) instead of failing",
    )


def _output_options(p: argparse.ArgumentParser, json_help: str, quiet: str = "print nothing") -> None:
    p.add_argument("--quiet", action="store_true", help=quiet)
    p.add_argument("--json", action="store_true", help=json_help)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="robotcal", description="Kinematic calibration of robot manipulators.")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", required=True)
    _add_demo(sub)
    _add_poses(sub)
    _add_simulate(sub)
    _add_identify(sub)
    _add_validate(sub)
    _add_report(sub)
    _add_models(sub)
    return p


def _add_demo(sub) -> None:
    d = sub.add_parser(
        "demo",
        help="reproduce the paper end to end (MuJoCo measurement, Gauss-Newton, validation)",
        description="Simulate the as-built paper-arm in MuJoCo along q_i = sin(t), identify d1..d7 "
        "from 14 poses by Gauss-Newton, and validate on the paper's and a held-out "
        "trajectory.",
    )
    d.add_argument(
        "--out",
        default="results/paper-arm",
        metavar="DIR",
        help="output folder for identified.json, table3.md and the PNG figures (default: %(default)s)",
    )
    d.add_argument(
        "--noise-mm",
        type=float,
        default=0.0,
        metavar="SIGMA",
        help="measurement noise, standard deviation per position axis in mm (default: 0)",
    )
    d.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the noise (default: 0)")
    _model_options(d, default="paper-arm", model_help="built-in model name or YAML file with an 'as_built' section")
    d.add_argument(
        "--params",
        default="d*",
        metavar="P",
        help="parameters to identify: names or patterns such as 'd*', 'd3,alpha2' (default: %(default)s)",
    )
    d.add_argument(
        "--poses",
        type=int,
        default=14,
        metavar="N",
        help="number of poses picked from the recorded trajectory (default: %(default)s)",
    )
    d.add_argument(
        "--strict",
        action="store_true",
        help="fail (exit 2) when the poses cannot determine every parameter, instead of holding "
        "the unidentifiable ones at nominal",
    )
    _output_options(
        d, "print the summary (identified.json) on stdout", quiet="print nothing; the exit status tells the outcome"
    )
    d.set_defaults(func=_cmd_demo)


def _add_poses(sub) -> None:
    ps = sub.add_parser(
        "poses",
        help="design calibration poses that maximise an observability index",
        description="Draw random candidate configurations within the joint limits (near-singular "
        "ones rejected), then choose COUNT of them by greedy addition and DETMAX "
        "exchanges to maximise the chosen observability index.",
    )
    _model_options(ps)
    ps.add_argument("--count", type=int, required=True, metavar="K", help="number of poses to choose")
    ps.add_argument(
        "--criterion",
        default="O1",
        choices=["O1", "O2", "O3", "O4", "O5"],
        help="observability index to maximise (default: %(default)s)",
    )
    ps.add_argument(
        "--candidates",
        type=int,
        default=2000,
        metavar="N",
        help="size of the random candidate pool (default: %(default)s)",
    )
    ps.add_argument(
        "--params",
        default="all",
        metavar="P",
        help="parameters the poses must determine (names, patterns, groups; default: %(default)s)",
    )
    ps.add_argument("--orientation", action="store_true", help="design for position and orientation measurements")
    ps.add_argument(
        "--marker",
        metavar="X,Y,Z",
        help="measured point's offset on the tool frame, m (as simulate's --marker): the design then "
        "counts the parameters that this point, not the tool frame's origin, can determine",
    )
    ps.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the candidate pool (default: 0)")
    ps.add_argument("--angle-unit", default="rad", choices=["rad", "deg"], help="unit of revolute joints in the file")
    ps.add_argument("--out", required=True, metavar="FILE", help="CSV file: one row per pose, joint names as header")
    _output_options(ps, "print the design as JSON", quiet="print nothing")
    ps.set_defaults(func=_cmd_poses)


def _servo_options(sm) -> None:
    sv = sm.add_argument_group("servos (each joint: kp_i = max(KP, (2 pi HZ)^2 x its largest joint-space inertia))")
    sv.add_argument(
        "--settle-time",
        type=float,
        default=5.0,
        metavar="S",
        help="longest wait for a pose to settle (every joint below 1e-6 rad/s), s (default: 5)",
    )
    sv.add_argument(
        "--servo-bandwidth",
        type=float,
        default=2.0,
        metavar="HZ",
        help="natural frequency every joint's servo reaches at least, whatever its load, Hz; "
        "0 keeps the fixed gain --kp (default: 2)",
    )
    sv.add_argument(
        "--kp",
        type=float,
        default=2000.0,
        metavar="N",
        help="smallest servo stiffness, N m/rad (N/m for prismatic joints) (default: 2000)",
    )
    sv.add_argument(
        "--gravity-compensation",
        default="auto",
        choices=["auto", "on", "off"],
        help="add each link's gravity torque to its joints, so that the arm settles at its commands; "
        "auto: on when the bandwidth raised a gain above --kp (a heavy arm) (default: auto)",
    )


def _kind_options(sm) -> None:
    g = sm.add_argument_group("what is measured: tool points, plane contacts (touch probe), ball-bar distances")
    g.add_argument(
        "--kind",
        default="point",
        metavar="K[,K]",
        help="point (tool positions, the pose options above), plane (touch-probe contacts on planes of the "
        "set-up) or distance (ball-bar pairs), or a comma list for a mixed file, e.g. point,plane (default: point)",
    )
    g.add_argument("--planes", type=int, default=3, metavar="K", help="planes of the set-up (default: 3)")
    g.add_argument("--contacts", type=int, default=8, metavar="N", help="contacts per plane, >= 3 (default: 8)")
    g.add_argument("--pairs", type=int, default=20, metavar="M", help="ball-bar pairs of poses (default: 20)")
    g.add_argument(
        "--bar-length",
        type=float,
        default=0.3,
        metavar="L",
        help="ball-bar length, m: each pair's nominal tool points are L apart (default: 0.3)",
    )


def _simulate_output_options(sm) -> None:
    sm.add_argument(
        "--seed",
        type=int,
        default=0,
        metavar="S",
        help="seed of the random poses, and the default of --error-seed and --noise-seed (default: 0)",
    )
    sm.add_argument(
        "--error-seed", type=int, metavar="S", help="seed of the --errors draw: the same robot (default: --seed)"
    )
    sm.add_argument("--noise-seed", type=int, metavar="S", help="seed of the measurement noise (default: --seed)")
    sm.add_argument("--length-unit", choices=["m", "mm", "cm"], help="lengths of a CSV output (default: m)")
    sm.add_argument("--angle-unit", choices=["rad", "deg"], help="angles of a CSV output (default: rad)")
    sm.add_argument("--out", required=True, metavar="FILE", help="output: .npz (native, with metadata) or .csv")
    sm.add_argument(
        "--truth",
        metavar="FILE",
        help="also write the simulated robot (as-built, marker included, in the world frame) as YAML, for "
        "evaluation; with plane or distance kinds its first line is a comment holding the set-up (planes, bar) as JSON",
    )


def _add_simulate(sub) -> None:
    sm = sub.add_parser(
        "simulate",
        help="simulate measurements of a robot in MuJoCo and write a measurement file",
        description="Drive a robot along a trajectory or to a list of poses in MuJoCo and record the "
        "measured joint values and tool point (from the simulator's state), with optional "
        "as-built errors, marker offset, device frame and noise.",
    )
    _model_options(sm)
    sm.add_argument("--as-built", action="store_true", help="simulate the file's as_built robot (YAML and built-ins)")
    sm.add_argument(
        "--errors",
        metavar="MM,MRAD",
        help="random as-built errors in every geometric parameter: std of lengths in mm and of angles in mrad "
        "(seeded; the encoder gains only with --gain-errors)",
    )
    sm.add_argument(
        "--gain-errors",
        type=float,
        metavar="PPM",
        help="random as-built errors in every encoder gain too: their std, parts per million (100 is 0.01 %%); "
        "drawn after --errors' from the same seed, which stay as they are (default: nominal gains)",
    )
    sm.add_argument(
        "--trajectory",
        default="paper",
        choices=["paper", "heldout"],
        help="sine trajectory: the paper's q_i = sin t, or the demo's held-out one (default: paper)",
    )
    sm.add_argument("--duration", type=float, default=10.0, metavar="S", help="trajectory duration, s (default: 10)")
    sm.add_argument("--sample-dt", type=float, default=0.1, metavar="S", help="sampling period, s (default: 0.1)")
    sm.add_argument(
        "--poses", metavar="FILE", help="settle at each pose of a poses CSV (robotcal poses output) instead"
    )
    sm.add_argument("--random", type=int, metavar="K", help="settle at K random non-singular poses instead (seeded)")
    _joint_limits_option(sm)
    sm.add_argument("--marker", metavar="X,Y,Z", help="measured point's offset on the tool frame, m")
    _servo_options(sm)
    _kind_options(sm)
    sm.add_argument(
        "--device-frame",
        metavar="X,Y,Z,R,P,Y",
        help="pose of the measuring device in the world (m, and roll, pitch, yaw in deg); data are in its frame",
    )
    sm.add_argument(
        "--noise-mm",
        type=float,
        default=0.0,
        metavar="SIGMA",
        help="position noise per axis, mm; for --kind distance the noise of each distance, for plane the "
        "probe's trigger noise along the normal (default: 0)",
    )
    sm.add_argument(
        "--joint-noise-mrad", type=float, default=0.0, metavar="SIGMA", help="joint-value noise, mrad (default: 0)"
    )
    sm.add_argument(
        "--orientation",
        action="store_true",
        help="the device measures the tool orientation too (default: positions only)",
    )
    sm.add_argument(
        "--noise-mrad",
        type=float,
        default=0.0,
        metavar="SIGMA",
        help="orientation noise per axis, mrad; needs --orientation (default: 0)",
    )
    _simulate_output_options(sm)
    _output_options(sm, "print a JSON summary", quiet="print nothing")
    sm.set_defaults(func=_cmd_simulate)


def _prior_arguments(idf) -> None:
    idf.add_argument(
        "--prior",
        default="estimated",
        choices=["estimated", "fixed", "off"],
        help="Gaussian prior on the robot's corrections: its scale per family (lengths, angles, gains) "
        "estimated from the data by marginal likelihood, fixed at the parameter scales, or none "
        "(default: %(default)s)",
    )
    idf.add_argument(
        "--param-scales",
        metavar="K=V,...",
        help="prior scales by family, parameter or pattern, with units: 'length=2mm,angle=1mrad,gain=500ppm,d3=5mm' "
        "(default: the nominal uncertainties, 1 mm, 1 mrad, 1000 ppm)",
    )


def _add_identify(sub) -> None:
    idf = sub.add_parser(
        "identify",
        help="calibrate a robot from a measurement file",
        description="Register the device frame, fit the base and tool frames (the 'before' model), "
        "choose the parameters (auto: by cross-validation), identify them, and report "
        "held-out accuracy with 95 % intervals. Writes the folder DIR as a unit: result.json, "
        "calibrated.{yaml,urdf,xml}, frames_only.yaml, report_data.npz and manifest.json.",
    )
    _model_options(idf)
    _data_options(idf)
    idf.add_argument(
        "--params",
        default="auto",
        metavar="P",
        help="parameters: auto (cross-validated choice), or names, patterns and groups such as "
        "'all', 'dh', 'joint_offsets,base,tool' (default: auto)",
    )
    idf.add_argument(
        "--holdout",
        type=float,
        default=0.25,
        metavar="FRACTION",
        help="fraction of poses held out for the accuracy figures, seeded; 0 uses all (default: 0.25)",
    )
    idf.add_argument(
        "--folds", type=int, metavar="K", help="K-fold cross-validation of the accuracy instead of one held-out part"
    )
    idf.add_argument(
        "--method",
        default="gauss-newton",
        choices=["gauss-newton", "levenberg-marquardt", "gn", "lm"],
        help="solver (default: gauss-newton)",
    )
    idf.add_argument(
        "--loss", default="linear", choices=["linear", "huber", "cauchy"], help="robust loss (default: linear)"
    )
    idf.add_argument(
        "--strict", action="store_true", help="fail (exit 2) when a parameter asked for is not identifiable"
    )
    _frame_option(
        idf,
        "fit: the data are in a measuring device's frame, registered and fitted (base_*); known: "
        "they are in the robot's base frame, nothing registered and base_* held (exit 1 when the residuals "
        "say they plainly are not)",
    )
    idf.add_argument(
        "--no-fallback",
        action="store_true",
        help="write the calibrated model even when it is significantly worse than the frames-only one on the "
        "held-out poses (default: write the frames-only model then, with a warning)",
    )
    _prior_arguments(idf)
    idf.add_argument(
        "--accept-implausible",
        action="store_true",
        help="write an implausible result anyway (data off the robot's scale, a robot length moved by more than "
        "20%% of the reach, residuals no device explains), marked implausible; the exit status stays 1",
    )
    idf.add_argument(
        "--seed", type=int, default=0, metavar="S", help="seed of the held-out split and the folds (default: 0)"
    )
    idf.add_argument(
        "--out",
        required=True,
        metavar="DIR",
        help="output folder, written as a unit with a manifest; it must not exist, be empty, or (with --force) "
        "hold an earlier result",
    )
    idf.add_argument("--force", action="store_true", help="replace an output folder that holds an earlier result")
    _output_options(idf, "print result.json on stdout", quiet="print nothing; the exit status tells the outcome")
    idf.set_defaults(func=_cmd_identify)


def _frame_option(p: argparse.ArgumentParser, what: str, default: str | None = "fit") -> None:
    p.add_argument(
        "--frame",
        choices=["fit", "known"],
        default=default,
        help=what + f" (default: {default or 'the rule of the result'})",
    )


def _add_validate(sub) -> None:
    va = sub.add_parser(
        "validate",
        help="check an earlier calibration against another measurement file",
        description="Check DIR against its manifest, evaluate DIR/calibrated.yaml (after) and "
        "DIR/frames_only.yaml (before: nominal kinematics with fitted frames) on a measurement "
        "file, with 95 % intervals on the RMS and on the paired difference; warns when the "
        "calibrated model is worse (exit 1 when significantly worse); writes validation.json.",
    )
    va.add_argument("--result", required=True, metavar="DIR", help="output folder of an earlier robotcal identify")
    _model_options(
        va,
        required=False,
        model_help="optional: the robot given to identify, checked against the result's "
        "chain (the result's calibrated.yaml is what is evaluated)",
    )
    _data_options(va)
    _frame_option(
        va,
        "the frame of the validation data: fit, the device frame the calibration fitted (or the base frame, "
        "for a result of --frame known); known, the robot's base frame (the device frame is taken off the models)",
        default=None,
    )
    va.add_argument("--out", metavar="DIR", help="folder for validation.json (default: the result folder)")
    _output_options(va, "print validation.json on stdout", quiet="print nothing")
    va.set_defaults(func=_cmd_validate)


def _add_report(sub) -> None:
    rp = sub.add_parser(
        "report",
        help="write a self-contained HTML report of an identification",
        description="Read the result folder DIR (from robotcal identify, checked against its manifest) "
        "and write DIR/report.html: fitted quantities, accuracy with its intervals, "
        "parameters, identifiability, correlations, residuals, trajectory plots and the "
        "accuracy map, with every warning. Images are embedded.",
    )
    rp.add_argument("result", metavar="DIR", help="output folder of robotcal identify")
    _output_options(rp, "print the report's path as JSON", quiet="print nothing")
    rp.set_defaults(func=_cmd_report)


def _add_models(sub) -> None:
    m = sub.add_parser("models", help="list the built-in robot models")
    _output_options(m, "print the list as JSON", quiet="print the names only, one a line")
    m.set_defaults(func=_cmd_models)


MAX_ERRORS = 1000.0
"""Largest ``simulate --errors`` standard deviation, mm and mrad: beyond, an as-built arm is no arm."""
MAX_GAIN_PPM = 1e4
"""Largest ``simulate --gain-errors`` standard deviation, ppm (1 %): beyond, an encoder is no encoder."""

SEEDS = ("seed", "error_seed", "noise_seed")
"""The seed options; numpy's generators take non-negative integers only."""


def _check_seeds(args: argparse.Namespace) -> None:
    for name in SEEDS:
        value = getattr(args, name, None)
        if value is not None and value < 0:
            raise DataError(f"--{name.replace('_', '-')} must be a non-negative integer, got {value}")


def _value_options(parser: argparse.ArgumentParser) -> tuple[set[str], set[str]]:
    """The options of every command that take a value, and every option string."""
    takes, every = set(), set()
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    for p in [parser] + [q for s in subs for q in s.choices.values()]:
        for a in p._actions:
            every.update(a.option_strings)
            if a.option_strings and a.nargs is None and isinstance(a, (argparse._StoreAction, argparse._AppendAction)):
                takes.update(a.option_strings)
    return takes, every


def _glue_dash_values(argv: Sequence[str], parser: argparse.ArgumentParser) -> list[str]:
    """``--marker -0.05,0,0`` as ``--marker=-0.05,0,0``: after an option that takes a value, a token that
    starts with a dash but is no option is that value (argparse alone wants it glued by ``=``)."""
    takes, every = _value_options(parser)
    out: list[str] = []
    for token in argv:
        glue = out and out[-1] in takes and token.startswith("-") and token.split("=")[0] not in every
        if glue:
            out[-1] = f"{out[-1]}={token}"
        else:
            out.append(token)
    return out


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

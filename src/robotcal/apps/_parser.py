"""The ``robotcal`` argument parser: every command's options, and the function that runs it.

:func:`build_parser` is also what ``docs/cli.md`` is generated from (``tools/docs_hooks.py``).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from robotcal.apps._commands import _cmd_demo, _cmd_identify, _cmd_models, _cmd_poses, _cmd_report, _cmd_validate
from robotcal.apps._compensate import add_compensate
from robotcal.apps._compliance import payload_option
from robotcal.apps._drift import add_identify_drift, add_simulate_drift
from robotcal.apps._dynamics import add_dynamics
from robotcal.apps._excite import add_excite
from robotcal.apps._simulate import _cmd_simulate
from robotcal.apps._streamed import add_stream_option
from robotcal.apps._study import add_study
from robotcal.apps._torquesim import torque_options


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="robotcal", description="Kinematic calibration of robot manipulators.")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", required=True)
    _add_demo(sub)
    _add_poses(sub)
    _add_simulate(sub)
    add_excite(sub, _model_options, _output_options)
    add_dynamics(sub, _model_options, _output_options)
    add_study(sub, _model_options, _output_options)
    _add_identify(sub)
    _add_validate(sub)
    _add_report(sub)
    add_compensate(sub)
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
    payload_option(ps)
    ps.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the candidate pool (default: 0)")
    ps.add_argument("--angle-unit", default="rad", choices=["rad", "deg"], help="unit of revolute joints in the file")
    ps.add_argument("--out", required=True, metavar="FILE", help="CSV file: one row per pose, joint names as header")
    _output_options(ps, "print the design as JSON", quiet="print nothing")
    ps.set_defaults(func=_cmd_poses)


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
    payload_option(sm, stiffness=True)
    _servo_options(sm)
    _kind_options(sm)
    sm.add_argument(
        "--device-frame",
        metavar="X,Y,Z,R,P,Y",
        help="pose of the measuring device in the world (m, and roll, pitch, yaw in deg); data are in its frame",
    )
    _noise_options(sm)
    add_simulate_drift(sm)
    torque_options(sm)
    _simulate_output_options(sm)
    _output_options(sm, "print a JSON summary", quiet="print nothing")
    sm.set_defaults(func=_cmd_simulate)


def _noise_options(sm) -> None:
    """What the device measures of the points, and the noise of every measurement."""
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
        "auto: on when the bandwidth raised a gain above --kp (a heavy arm), off on elastic joints (--stiffness, "
        "kuka-kr210 --as-built), whose springs carry the weight (default: auto)",
    )


def _kind_options(sm) -> None:
    g = sm.add_argument_group("what is measured: tool points, plane contacts (touch probe), ball-bar distances")
    g.add_argument(
        "--kind",
        default="point",
        metavar="K[,K]",
        help="point (tool positions, the pose options above), plane (touch-probe contacts on planes of the "
        "set-up) or distance (ball-bar pairs), or a comma list for a mixed file, e.g. point,plane; or torque alone, "
        "a joint-torque log (its options below) (default: point)",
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
    _fit_options(idf)
    add_identify_drift(idf)
    add_stream_option(idf)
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
    payload_option(idf)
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


def _fit_options(idf) -> None:
    """What ``identify`` fits, how, and on which poses."""
    idf.add_argument(
        "--params",
        default="auto",
        metavar="P",
        help="parameters: auto (cross-validated choice), or names, patterns and groups such as "
        "'all', 'dh', 'joint_offsets,base,tool'; the groups compliance and drift only by name, as 'all,compliance' "
        "(default: auto)",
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
        "calibrated model is worse (exit 1 when significantly worse); writes validation.json. A streamed "
        "result (identify --chunk-poses) has no frames_only.yaml: its before model is the nominal robot.",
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
        "accuracy map, with every warning. Images are embedded. A streamed result's report (identify "
        "--chunk-poses) shows what its folder holds and lists what a streamed fit does not compute.",
    )
    rp.add_argument("result", metavar="DIR", help="output folder of robotcal identify")
    _output_options(rp, "print the report's path as JSON", quiet="print nothing")
    rp.set_defaults(func=_cmd_report)


def _add_models(sub) -> None:
    m = sub.add_parser("models", help="list the built-in robot models")
    _output_options(m, "print the list as JSON", quiet="print the names only, one a line")
    m.set_defaults(func=_cmd_models)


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
        help="make physically invalid link inertias consistent (with a warning naming the link and the change); "
        "simulate always does, and poses, identify and validate leave them out, with a warning",
    )


def _output_options(p: argparse.ArgumentParser, json_help: str, quiet: str = "print nothing") -> None:
    p.add_argument("--quiet", action="store_true", help=quiet)
    p.add_argument("--json", action="store_true", help=json_help)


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

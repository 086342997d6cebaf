"""The ``robotcal`` command line.

Exit status: 0 on success, 1 when an identification did not converge, 2 on bad input (the
message names the problem on one line).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence

import numpy as np
from rich.console import Console
from rich.table import Table

from robotcal.errors import RobotcalError

EXIT_OK, EXIT_NOT_CONVERGED, EXIT_BAD_INPUT = 0, 1, 2


def _cmd_models(args: argparse.Namespace, out: Console) -> int:
    from robotcal.builtin import builtin_models, load_builtin

    rows = []
    for name in builtin_models():
        m = load_builtin(name)
        conv = sorted({j.convention for j in m.joints})
        rows.append({"name": name, "joints": m.n_joints, "convention": ",".join(conv),
                     "description": m.description.split(";")[0].split(". ")[0].strip() if m.description else ""})
    if args.json:
        print(json.dumps(rows, indent=2))
        return EXIT_OK
    table = Table(title="Built-in models")
    for col in ("name", "joints", "convention", "description"):
        table.add_column(col)
    for r in rows:
        table.add_row(r["name"], str(r["joints"]), r["convention"], r["description"])
    out.print(table)
    return EXIT_OK


def _cmd_demo(args: argparse.Namespace, out: Console) -> int:
    from robotcal.demo import run_paper_demo

    quiet = args.quiet or args.json
    kwargs = dict(noise_mm=args.noise_mm, seed=args.seed, model=args.model, parameters=args.params, n_poses=args.poses,
                  strict=args.strict)
    if quiet:
        outcome = run_paper_demo(args.out, **kwargs)
    else:
        with out.status("starting") as status:
            outcome = run_paper_demo(args.out, **kwargs, progress=lambda msg: status.update(msg))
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
    t = Table(title=f"Identification: {s['status']} in {s['iterations']} iterations, "
                    f"{s['poses']['count']} poses, condition number {s['condition_number']:.3g}")
    for col in ("parameter", "initial", "identified", "std", "as-built", "error"):
        t.add_column(col, justify="right")
    for p in s["parameters"]:
        # lengths in m and mm, angles in deg and mdeg: the units a user reads
        big, small, u1, u2 = (1.0, 1e3, "m", "mm") if p["unit"] == "m" else (57.29577951308232, 57295.77951308232, "deg", "mdeg")
        t.add_row(p["name"], f"{p['initial'] * big:.4f} {u1}", f"{p['identified'] * big:.6f} {u1}",
                  f"{p['std'] * small:.3g} {u2}", f"{p['truth'] * big:.4f} {u1}", f"{p['error'] * small:+.3g} {u2}")
    out.print(t)
    v = Table(title="Validation: tool position error, design model (before) vs identified (after)")
    for col in ("trajectory", "RMS before", "RMS after", "max before", "max after", "predicted* after"):
        v.add_column(col, justify="right")
    for key, label in (("paper", "paper (fit poses from it)"), ("heldout", "held-out")):
        r = s["validation"]["trajectories"][key]
        v.add_row(label, f"{r['rms_before_mm']:.4g}", f"{r['rms_after_mm']:.4g}",
                  f"{r['max_before_mm']:.4g}", f"{r['max_after_mm']:.4g}", f"{r['predicted_model_rms_mm']:.3g}")
    out.print(v)
    out.print("All figures in mm. *RMS error expected from the parameters' standard errors alone.")
    for w in s["warnings"]:
        out.print(f"[yellow]warning:[/yellow] {w}")
    if s["noise_mm"] > 0:
        out.print(f"Noise floor of the after-figures: RMS {s['validation']['noise_floor_rms_mm']:.3g} mm "
                  "(measurement noise alone, for a perfect model)")
    pdz = s.get("pose_design")
    if pdz:
        t = Table(title=f"Pose design: the paper's {pdz['paper_poses']['poses']} sine poses against "
                        f"{pdz['designed_poses']['poses']} designed poses (O1, DETMAX), {pdz['noise_mm']:g} mm noise")
        for col in ("poses", "param RMS error [mm]", "held-out RMS [mm]", "condition number", "O1"):
            t.add_column(col, justify="right")
        for key, label in (("paper_poses", "paper (sine)"), ("designed_poses", "designed")):
            r = pdz[key]
            err = "-" if r["param_rms_error_mm"] is None else f"{r['param_rms_error_mm']:.3g}"
            t.add_row(label, err, f"{r['holdout_rms_mm']:.3g}", f"{r['condition_number']:.3g}", f"{r['O1']:.3g}")
        out.print(t)
    out.print("Wrote " + ", ".join(files))


def _cmd_poses(args: argparse.Namespace, out: Console) -> int:
    from robotcal.builtin import resolve_model_path
    from robotcal.design import candidate_poses, design_poses
    from robotcal.files import write_text_atomic
    from robotcal.robot import load_model

    model = load_model(resolve_model_path(args.model))
    pool = candidate_poses(model, args.candidates, seed=args.seed)
    plan = design_poses(model, pool, args.count, args.params, criterion=args.criterion,
                        use_orientation=args.orientation)
    deg = args.angle_unit == "deg"
    scale = np.array([np.degrees(1.0) if (j.revolute and deg) else 1.0 for j in model.joints])
    units = f"# units: angle={'deg' if deg else 'rad'} length=m"
    meta = (f"# robotcal poses: model={model.name} count={args.count} criterion={args.criterion} "
            f"value={plan.value:.6g} candidates={args.candidates} seed={args.seed} params={args.params}")
    lines = [meta, units, ",".join(model.joint_names)]
    lines += [",".join(f"{v:.12g}" for v in row) for row in plan.q * scale]
    write_text_atomic(args.out, "\n".join(lines) + "\n")
    summary = {"out": str(args.out), **plan.to_dict()}
    if args.json:
        print(json.dumps(summary, indent=2))
    elif not args.quiet:
        obs = ", ".join(f"{k} {v:.4g}" for k, v in plan.observability.items())
        out.print(f"Designed {args.count} poses of {model.name} from {args.candidates} candidates "
                  f"({len(plan.parameters)} identifiable parameters): {args.criterion} = {plan.value:.4g} "
                  f"(greedy {plan.greedy_value:.4g}, {plan.swaps} exchanges in {plan.passes} passes)")
        out.print(f"Observability: {obs}")
        if plan.unidentifiable:
            out.print(f"[yellow]warning:[/yellow] no poses of this pool determine: {', '.join(plan.unidentifiable)}")
        out.print(f"Wrote {args.out}")
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="robotcal", description="Kinematic calibration of robot manipulators.")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", required=True)

    d = sub.add_parser("demo", help="reproduce the paper end to end (MuJoCo measurement, Gauss-Newton, validation)",
                       description="Simulate the as-built paper-arm in MuJoCo along q_i = sin(t), identify d1..d7 "
                                   "from 14 poses by Gauss-Newton, and validate on the paper's and a held-out "
                                   "trajectory.")
    d.add_argument("--out", default="results/paper-arm", metavar="DIR",
                   help="output folder for identified.json, table3.md and the PNG figures (default: %(default)s)")
    d.add_argument("--noise-mm", type=float, default=0.0, metavar="SIGMA",
                   help="measurement noise, standard deviation per position axis in mm (default: 0)")
    d.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the noise (default: 0)")
    d.add_argument("--model", default="paper-arm", metavar="M",
                   help="built-in model name or YAML file with an 'as_built' section (default: %(default)s)")
    d.add_argument("--params", default="d*", metavar="P",
                   help="parameters to identify: names or patterns such as 'd*', 'd3,alpha2' (default: %(default)s)")
    d.add_argument("--poses", type=int, default=14, metavar="N",
                   help="number of poses picked from the recorded trajectory (default: %(default)s)")
    d.add_argument("--strict", action="store_true",
                   help="fail (exit 2) when the poses cannot determine every parameter, instead of holding "
                        "the unidentifiable ones at nominal")
    d.add_argument("--quiet", action="store_true", help="print nothing; the exit status tells the outcome")
    d.add_argument("--json", action="store_true", help="print the summary (identified.json) on stdout")
    d.set_defaults(func=_cmd_demo)

    ps = sub.add_parser("poses", help="design calibration poses that maximise an observability index",
                        description="Draw random candidate configurations within the joint limits (near-singular "
                                    "ones rejected), then choose COUNT of them by greedy addition and DETMAX "
                                    "exchanges to maximise the chosen observability index.")
    ps.add_argument("--model", required=True, metavar="M", help="built-in model name or YAML description")
    ps.add_argument("--count", type=int, required=True, metavar="K", help="number of poses to choose")
    ps.add_argument("--criterion", default="O1", choices=["O1", "O2", "O3", "O4", "O5"],
                    help="observability index to maximise (default: %(default)s)")
    ps.add_argument("--candidates", type=int, default=2000, metavar="N",
                    help="size of the random candidate pool (default: %(default)s)")
    ps.add_argument("--params", default="all", metavar="P",
                    help="parameters the poses must determine (names, patterns, groups; default: %(default)s)")
    ps.add_argument("--orientation", action="store_true", help="design for position and orientation measurements")
    ps.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the candidate pool (default: 0)")
    ps.add_argument("--angle-unit", default="rad", choices=["rad", "deg"], help="unit of revolute joints in the file")
    ps.add_argument("--out", required=True, metavar="FILE", help="CSV file: one row per pose, joint names as header")
    ps.add_argument("--quiet", action="store_true", help="print nothing")
    ps.add_argument("--json", action="store_true", help="print the design as JSON")
    ps.set_defaults(func=_cmd_poses)

    m = sub.add_parser("models", help="list the built-in robot models")
    m.add_argument("--json", action="store_true", help="print the list as JSON")
    m.set_defaults(func=_cmd_models)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``robotcal`` console script; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    out = Console(stderr=False)
    try:
        return int(args.func(args, out))
    except RobotcalError as e:
        msg = " ".join(str(e).split())
        print(f"robotcal: error: {msg}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

"""The ``study`` command: a Monte Carlo "how many poses do I need" study (:func:`robotcal.workflow.pose_study`).

The chunks are saved as they finish into ``OUT.partial/`` beside the output folder; the same
command resumes from them after an interruption. The output folder (``study.json``,
``study.csv``, ``study.png``, its manifest) is written whole once every chunk is done, and the
partial folder is removed then: nothing partial looks complete.

The library is imported inside the functions, so that ``robotcal --help`` stays light.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from contextlib import ExitStack
from pathlib import Path
from typing import TYPE_CHECKING, Any

from robotcal.apps._common import EXIT_OK, _check_number, _check_out, _locked, _noted, _robot, _shown
from robotcal.core import DataError

if TYPE_CHECKING:  # imported where used, so that `robotcal --help` stays light (bench/startup_bench.py)
    from rich.console import Console


def add_study(sub: Any, model_options: Any, output_options: Any) -> None:
    """The ``study`` command's parser (registered by :func:`robotcal.apps._parser.build_parser`)."""
    st = sub.add_parser(
        "study",
        help="Monte Carlo study: how accurate a calibration with K poses is, for your tolerances and instrument",
        description="For each pose count, design the poses on the nominal robot; then for each trial draw an "
        "as-built robot from the tolerances, measure it at those poses with the stated noise, calibrate and "
        "validate on held-out poses. Prints and writes the distribution (median, 10-90 %%) of the held-out "
        "accuracy and of the parameter errors against the number of poses.",
    )
    model_options(st)
    g = st.add_argument_group("study")
    g.add_argument(
        "--tolerances",
        required=True,
        metavar="T.yaml",
        help="YAML of per-parameter standard deviations of the manufacturing errors (d*: 0.5 mm)",
    )
    g.add_argument("--poses", required=True, metavar="K,K,...", help="pose counts to compare, e.g. 10,20,40,80")
    g.add_argument("--trials", required=True, type=int, metavar="N", help="robots per pose count")
    g.add_argument("--noise-mm", required=True, type=float, metavar="S", help="measurement noise per axis, mm")
    g.add_argument("--params", metavar="P", help="parameters calibrated (default: those the tolerances give an error)")
    g.add_argument(
        "--criterion",
        default="O1",
        choices=["O1", "O2", "O3", "O4", "O5"],
        help="observability index of the pose design (default: %(default)s)",
    )
    g.add_argument(
        "--prior",
        default="fixed",
        choices=["fixed", "off"],
        help="fixed: Gaussian prior at each fitted parameter's tolerance, noise known; off: none "
        "(default: %(default)s)",
    )
    g.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the whole study (default: 0)")
    g.add_argument("--heldout", type=int, default=100, metavar="H", help="held-out poses (default: %(default)s)")
    g.add_argument(
        "--candidates",
        type=int,
        default=2000,
        metavar="C",
        help="candidate pool of the pose design (default: %(default)s)",
    )
    g.add_argument("--chunk", type=int, default=500, metavar="R", help="robots per chunk (default: %(default)s)")
    g.add_argument(
        "--simulate",
        action="store_true",
        help="measure in MuJoCo (the servos settle each as-built robot at each pose; the [sim] extra) "
        "instead of by its kinematics",
    )
    _cluster_options(st)
    st.add_argument("--out", required=True, metavar="DIR", help="result folder: study.json, study.csv, study.png")
    st.add_argument("--force", action="store_true", help="replace a result folder written before")
    output_options(st, "print the study as JSON")
    st.set_defaults(func=_cmd_study)  # fmt: skip


def _cluster_options(st: Any) -> None:
    """The options that run the chunks on a Dask cluster."""
    c = st.add_argument_group("cluster (the [cluster] extra: dask[distributed])")
    c.add_argument("--workers", type=int, metavar="N", help="run the chunks on a local Dask cluster of N processes")
    c.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run the chunks on an existing Dask cluster")
    c.add_argument(
        "--timeout",
        type=float,
        default=30.0,
        metavar="S",
        help="seconds to wait for the scheduler or workers (default: %(default)s)",
    )


def _counts(text: str) -> list[int]:
    try:
        counts = [int(t) for t in text.split(",") if t.strip()]
    except ValueError:
        raise DataError(f"--poses must be comma-separated whole numbers of poses, got {text!r}") from None
    if not counts or min(counts) < 1:
        raise DataError(f"--poses must list positive numbers of poses, got {text!r}")
    return counts


def _checks(args: argparse.Namespace) -> list[int]:
    """Refuse bad options before any work; returns the pose counts."""
    counts = _counts(args.poses)
    _check_number(args.noise_mm, "--noise-mm", "mm")
    for flag, v in (("--trials", args.trials), ("--heldout", args.heldout), ("--chunk", args.chunk)):
        if v < 1:
            raise DataError(f"{flag} must be a positive number, got {v}")
    if args.workers is not None and args.scheduler is not None:
        raise DataError("give either --workers (a local cluster) or --scheduler (an existing one), not both")
    if args.workers is not None and args.workers < 1:
        raise DataError(f"--workers must be a positive number of processes, got {args.workers}")
    _check_number(args.timeout, "--timeout", "s")
    return counts


def _partial(out: str) -> Path:
    """The checkpoint folder of ``--out``: its chunks while the study runs."""
    p = Path(out)
    return p.parent / f"{p.name}.partial"


def _cmd_study(args: argparse.Namespace, out: Console) -> int:
    counts = _checks(args)
    _check_out(args.out, args.force)
    with _locked(args.out, args):
        return _study(args, out, counts)


def _progress(tell: Any, started: float) -> Any:
    def progress(done: int, total: int) -> None:
        elapsed = time.monotonic() - started
        left = f", about {elapsed / done * (total - done):.0f} s left" if 0 < done < total else ""
        tell(f"robots {done}/{total}{left}", done, total)

    return progress


def _study(args: argparse.Namespace, out: Console, counts: list[int]) -> int:
    from robotcal.apps._progress import activity
    from robotcal.workflow import dask_runner, load_tolerances, plan_study, run_study

    if args.simulate:  # the [sim] extra, before any work (a MissingExtraError naming it otherwise)
        from robotcal.simulation import Simulator  # noqa: F401
    model = _robot(args, kinematic=not args.simulate, repair=args.simulate)
    tolerance = load_tolerances(args.tolerances, model)
    options = {"parameters": args.params if args.params is not None else _drawn(args, out, model, tolerance, counts), "criterion": args.criterion, "prior": args.prior, "seed": args.seed,
               "heldout": args.heldout, "candidates": args.candidates, "chunk": args.chunk,
               "simulate": args.simulate}  # fmt: skip
    with ExitStack() as stack, _noted(args, "note"):
        tell = stack.enter_context(activity(out, f"pose study of {model.name}", bar=True, **_shown(args)))
        tell(f"designing {', '.join(map(str, counts))} poses")
        plan = plan_study(model, tolerance, counts, args.trials, args.noise_mm * 1e-3, **options)
        runner = None
        if args.workers is not None or args.scheduler is not None:
            tell("connecting to the cluster")
            runner = stack.enter_context(dask_runner(args.workers, args.scheduler, args.timeout))
        study = run_study(plan, runner, _partial(args.out), _progress(tell, time.monotonic()))
    _write(args, study)
    _print_study(args, out, study.to_dict())
    return EXIT_OK


def _drawn(args: argparse.Namespace, out: Console, model: Any, tolerance: Any, counts: list[int]) -> list[str]:
    """The default --params: the parameters the tolerances draw that tool points can tell apart (a URDF's
    tolerances on every length draw some that no pose can: they are drawn, held at nominal, and said so)."""
    from robotcal.design import candidate_poses, design_poses

    drawn = [n for n, std in zip(model.parameter_names, tolerance) if std > 0]
    if not drawn:
        raise DataError(f"{args.tolerances}: every standard deviation is 0; there is nothing to calibrate")
    pool = candidate_poses(model, max(args.candidates, max(counts)), seed=args.seed)
    held = set(design_poses(model, pool, max(counts), drawn).unidentifiable)
    if held and not (args.quiet or args.json):
        shown = ", ".join(n for n in drawn if n in held)
        print(
            f"robotcal: note: --params (not given): calibrating the {len(drawn) - len(held)} parameters the tolerances draw "
            f"that tool points can tell apart; drawn but held at nominal, as no pose determines them: {shown}",
            file=sys.stderr,
        )
    return [n for n in drawn if n not in held]


def _csv(doc: dict[str, Any]) -> str:
    head = ["poses", "heldout_rms_median_mm", "heldout_rms_p10_mm", "heldout_rms_p90_mm", "median_ci_low_mm",
            "median_ci_high_mm", "length_rms_median_mm", "angle_rms_median_mrad", "failed"]  # fmt: skip
    lines = [",".join(head)]
    for r in doc["rows"]:
        h = r["heldout_rms_m"]
        fam = r["parameter_rms"]
        cells = [r["poses"], *(None if h[k] is None else h[k] * 1e3 for k in ("median", "p10", "p90"))]
        cells += [None, None] if h["median_ci"] is None else [v * 1e3 for v in h["median_ci"]]
        cells += [
            fam[f]["median"] * 1e3 if f in fam and fam[f]["median"] is not None else None for f in ("length", "angle")
        ]
        cells.append(sum(r["failed"].values()))
        lines.append(",".join("" if c is None else (f"{c:.6g}" if isinstance(c, float) else str(c)) for c in cells))
    return "\n".join(lines) + "\n"


def _write(args: argparse.Namespace, study: Any) -> None:
    """The result folder, whole (the plot when matplotlib is there, else a note), then the partial folder removed."""
    import os
    import tempfile

    from robotcal.io import json_bytes, write_folder

    doc = study.to_dict()
    files = {"study.json": json_bytes(doc), "study.csv": _csv(doc).encode()}
    try:
        from robotcal.report import plot_pose_study

        with tempfile.TemporaryDirectory() as tmp:
            png = plot_pose_study(doc, os.path.join(tmp, "study.png"))
            files["study.png"] = png.read_bytes()
    except ImportError as e:  # the [report] extra
        if not args.quiet:
            print(f"robotcal: note: no study.png: {e}", file=sys.stderr)
    write_folder(args.out, files, force=args.force, command="study")
    shutil.rmtree(_partial(args.out), ignore_errors=True)


def _print_study(args: argparse.Namespace, out: Console, doc: dict[str, Any]) -> None:
    import json

    from rich.table import Table

    if args.json:
        print(json.dumps(doc, indent=2))
        return
    if args.quiet:
        return
    inputs = doc["inputs"]
    t = Table(title=f"{inputs['model']}: held-out RMS error after calibration, and RMS error of the fitted "
              f"parameters ({inputs['trials']} robots per row)")  # fmt: skip
    for col in ("poses", "median mm", "10-90 % mm", "95 % CI", "lengths mm", "angles mrad", "failed"):
        t.add_column(col, justify="right")
    for r in doc["rows"]:
        h, fam = r["heldout_rms_m"], r["parameter_rms"]
        mm = lambda v: "-" if v is None else f"{v * 1e3:.3g}"  # noqa: E731
        ci = "-" if h["median_ci"] is None else f"{mm(h['median_ci'][0])}-{mm(h['median_ci'][1])}"
        t.add_row(str(r["poses"]), mm(h["median"]), f"{mm(h['p10'])}-{mm(h['p90'])}", ci,
                  mm(fam["length"]["median"]) if "length" in fam else "-",
                  mm(fam["angle"]["median"]) if "angle" in fam else "-", str(sum(r["failed"].values())))  # fmt: skip
    out.print(t)
    nominal = doc["nominal_heldout_rms_m"]["median"]
    out.print(f"nominal robot (uncalibrated): held-out RMS median {nominal * 1e3:.3g} mm")
    out.print(f"prior: {inputs['prior']['summary']}; noise {inputs['noise_m'] * 1e3:.3g} mm per axis; "
              f"fitted: {', '.join(inputs['parameters'])}; measured by {inputs['measured']}")  # fmt: skip
    out.print(
        f"written: {args.out}/study.json, study.csv" + (", study.png" if Path(args.out, "study.png").exists() else "")
    )

"""The commands ``models``, ``demo``, ``poses``, ``identify``, ``report`` and ``validate`` (``simulate``:
:mod:`robotcal.apps._simulate`): each reads its options, calls the library and prints.

The library is imported inside each command, so that ``robotcal --help`` stays light.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import TYPE_CHECKING, Any

from robotcal.apps._common import (
    EXIT_NOT_CONVERGED,
    EXIT_OK,
    _check_out,
    _locked,
    _noted,
    _read,
    _refuse_second_marker,
    _robot,
    _shown,
    _with_marker,
)
from robotcal.apps._compliance import payload_from_data, with_payload_option
from robotcal.apps._drift import with_drift
from robotcal.apps._printing import (
    BEFORE_AFTER,
    _block_title,
    _print_comparison,
    _print_demo,
    _print_dropped,
    _print_identify,
    _warn,
    cli_message,
    print_figures,
)
from robotcal.apps._streamed import streamed_identify
from robotcal.core import DataError, ImplausibleError, RobotcalError

if TYPE_CHECKING:  # imported where used, so that `robotcal --help` stays light (bench/startup_bench.py)
    from rich.console import Console


def _cmd_models(args: argparse.Namespace, out: Console) -> int:

    from robotcal.io import builtin_models, load_builtin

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


def _cmd_poses(args: argparse.Namespace, out: Console) -> int:
    from robotcal.apps._progress import activity
    from robotcal.design import candidate_poses, design_poses
    from robotcal.io import write_poses

    _refuse_second_marker(args)  # a truth file's tool carries its marker already
    model = _with_marker(_robot(args, kinematic=True), args.marker)  # design for the point the device will measure
    model = with_payload_option(args, model)  # and for the load it will carry (compliance)
    with activity(out, f"designing {args.count} poses from {args.candidates} candidates", **_shown(args)):
        pool = candidate_poses(model, args.candidates, seed=args.seed)
        plan = design_poses(
            model, pool, args.count, args.params, criterion=args.criterion, use_orientation=args.orientation
        )
    meta = (
        f"robotcal poses: model={model.name} count={args.count} criterion={args.criterion} "
        f"value={plan.value:.6g} candidates={args.candidates} seed={args.seed} params={args.params}"
        + (f" marker={args.marker}" if args.marker else "")
        + (f" payload={args.payload}" if args.payload else "")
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
    from robotcal.workflow import calibrate

    if args.chunk_poses is not None:  # the file streamed through the chunked fit (robotcal.apps._streamed)
        return streamed_identify(args, out)

    opts = dict(method=args.method, loss=args.loss, unidentifiable="error" if args.strict else "reduce")
    with activity(out, f"calibrating {Path(str(args.model)).stem}", bar=True, **_shown(args)) as tell:
        tell("reading the robot and the data")  # a large description or file takes a while too
        model = with_payload_option(args, with_drift(args, _robot(args, kinematic=True)))
        data, report = _read(args, model)
        model, said = payload_from_data(args, model, data)
        if said:  # in result.json's warnings, with the robot reader's
            args.model_warnings.append(cli_message(said))
            if not (args.quiet or args.json):
                _warn(out, said)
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
        summary = _write_result(args, c, model, data, report)
    if args.json:
        print(json.dumps(summary, indent=2, allow_nan=False))
    elif not args.quiet:
        _print_identify(summary, out)
        out.print(f"Wrote {args.out}: " + ", ".join(summary["files"] + ["manifest.json"]), highlight=False)
    if c.frame_failed:  # the data are plainly not in the base frame: the result says so, and so does the exit
        print(f"robotcal: error: {cli_message(c.frame['check']['message'])}", file=sys.stderr)
        return EXIT_NOT_CONVERGED
    return EXIT_OK if c.result.converged and c.status != "implausible" else EXIT_NOT_CONVERGED


def _write_result(args: argparse.Namespace, c, model, data, report) -> dict[str, Any]:
    """Write the result folder of ``identify`` (the calibration ``c``, the sources it came from); its summary."""
    from robotcal.workflow import write_bundle

    with _noted(args, "warning"):  # what the writing had to say (a folder that could not be synced)
        return write_bundle(
            c,
            args.out,
            data,  # the bundle takes a trajectory's plots from its first block of points
            force=args.force,
            sources={
                "read": report.to_dict(),
                "model_source": str(args.model),
                "model_description": model.description,
                "model_warnings": args.model_warnings,
                "data": str(args.data),
            },
        )


def _cmd_report(args: argparse.Namespace, out: Console) -> int:
    from robotcal.apps._progress import activity
    from robotcal.report import write_report

    with activity(out, "writing the report", **_shown(args)), _noted(args, "note"):
        path = write_report(args.result)
    if args.json:
        print(json.dumps({"report": str(path)}))
    elif not args.quiet:
        out.print(f"Wrote {path}")
    return EXIT_OK


def _cmd_validate(args: argparse.Namespace, out: Console) -> int:
    from pathlib import Path

    from robotcal.io import check_derived_file
    from robotcal.workflow import read_result

    read_result(args.result)  # a folder that is no result is refused before a lock is taken
    target = Path(args.out or args.result)
    check_derived_file(target, "validation.json")
    with _locked(target, args):
        check_derived_file(target, "validation.json")  # again, under the lock
        return _validate(args, out, target)


def _validate(args: argparse.Namespace, out: Console, target) -> int:
    from pathlib import Path

    from robotcal.apps._progress import activity
    from robotcal.io import write_json_atomic
    from robotcal.workflow import read_result, validate

    rdir = Path(args.result)
    bundle = read_result(rdir)  # identify's full result, or a streamed one (--chunk-poses)
    calibrated = bundle.calibrated
    if args.model is not None:  # the same robot options as identify: check that they name the calibrated chain
        chosen = _robot(args, kinematic=True)
        if [j.name for j in chosen.joints] != [j.name for j in calibrated.joints]:
            from robotcal.core import ModelError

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
        **({"before_model": checked["before_model"]} if "before_model" in checked else {}),
        "warnings": warnings,
        "read": report.to_dict(),
    }
    write_json_atomic(target / "validation.json", res)
    if args.json:
        print(json.dumps(res, indent=2))
    elif not args.quiet:
        _print_validation(res, blocks, args, out, target)
    return EXIT_NOT_CONVERGED if any(b["verdict"] == "worse" for b in blocks) else EXIT_OK


def _print_validation(res: dict[str, Any], blocks: list[dict], args: argparse.Namespace, out: Console, target) -> None:
    """The console's validation: each block's comparison, the frame rule, a streamed result's before model."""
    caption = "before: the nominal robot; after: the calibrated robot" if "before_model" in res else BEFORE_AFTER
    for b in blocks:
        _print_comparison(b, f"{_block_title(b, 'validation')} of {args.data}, mm", out, caption)
    f = res["frame"]
    out.print(
        f"Frame: --frame {f['rule']} ({f['meaning']}; the result's rule: --frame {f['result_rule']})",
        highlight=False,
    )
    if "before_model" in res:  # a streamed result's before model is the nominal robot
        out.print(f"Streamed result: {res['before_model']}", highlight=False)
    for w in res["warnings"]:
        _warn(out, w)
    out.print(f"Wrote {target / 'validation.json'}", highlight=False)

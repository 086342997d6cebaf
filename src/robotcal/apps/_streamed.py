"""``robotcal identify --chunk-poses N``: a file of points fitted in memory bounded by N poses.

The CSV file is streamed (:func:`robotcal.io.stream_csv`: the reader's checks and messages, N rows at a
time) through :func:`robotcal.identification.identify_chunked`, which makes one pass over it per
Gauss-Newton iteration and accumulates the normal equations; the first pass parses the CSV and keeps
the chunks in an anonymous temporary file (``spill=True``, about 90 bytes a pose), which the later
passes read. A native ``.npz`` file is read whole and fitted in chunks. It fits what ``identify --frame known --holdout 0 --prior off --loss linear --params P`` fits:
the parameters named, with the tool point, in the robot's base frame; what the poses cannot determine
is held at nominal (``--strict``: refused), by ``identify``'s base-set rule. Nothing else of
``identify`` is run: no device frame is registered, no poses are held out (the residuals are the
fitted poses'), and the known-frame, extent and plausibility checks are not made; ``result.json`` and
the console say so. The folder holds ``result.json``, ``calibrated.yaml`` and ``manifest.json``.

The choice is explicit (no size switches it on): the streamed fit does less than ``identify``, so a
file does not silently get the smaller result for being large.
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING, Any

from robotcal.apps._common import EXIT_NOT_CONVERGED, EXIT_OK, _names, _robot, _shown
from robotcal.apps._printing import _print_dropped, _warn, cli_message
from robotcal.core import DataError

if TYPE_CHECKING:  # imported where used, so that `robotcal --help` stays light (bench/startup_bench.py)
    from rich.console import Console

STREAMED_FILES = ("result.json", "calibrated.yaml")
"""The files of a streamed result (besides ``manifest.json``)."""
NOT_RUN = (
    "a streamed fit (--chunk-poses): the data are taken to be in the robot's base frame (--frame known, "
    "base_* held at nominal) without identify's known-frame check, and neither the data's extent nor the "
    "fitted robot's plausibility is checked"
)
NO_HOLDOUT = (
    "no poses were held out (a streamed fit): there is no accuracy figure; the residual RMS is that of the fitted "
    "poses themselves, an optimistic figure"
)


def add_stream_option(idf: argparse.ArgumentParser) -> None:
    """``identify``'s ``--chunk-poses``."""
    idf.add_argument(
        "--chunk-poses",
        type=int,
        metavar="N",
        help="stream the file through a chunked fit, N poses at a time, in memory bounded by N: a file of points, "
        "with --frame known --holdout 0 --prior off and named --params; writes result.json and calibrated.yaml",
    )


def _conflicts(args: argparse.Namespace) -> list[str]:
    """The options a streamed fit needs and did not get."""
    need = []
    if args.frame != "known":
        need.append("--frame known (the data in the robot's base frame: no device frame is registered)")
    if args.holdout != 0 or args.folds:
        need.append("--holdout 0 and no --folds (no poses held out: the fit's residuals are reported)")
    if str(args.params).strip() == "auto":
        need.append("--params NAMES (not auto: no cross-validated choice)")
    if args.prior != "off":
        need.append("--prior off")
    if args.loss != "linear":
        need.append("--loss linear")
    if args.method not in ("gauss-newton", "gn"):
        need.append("--method gauss-newton")
    need += [
        f"no {flag}" for flag in ("--drift", "--payload", "--param-scales") if getattr(args, flag[2:].replace("-", "_"))
    ]
    return need


def _fitted(model: Any, params: str) -> list[str]:
    """The parameters ``identify --frame known`` fits for ``params``: those named with the tool point, base_* held."""
    from robotcal.params import ParameterSpace, select_names

    held = set(select_names(model, "base"))
    chosen = set(select_names(model, params)) | set(select_names(model, "tool"))
    return [n for n in ParameterSpace.from_model(model).names if n in chosen and n not in held]


class _Passes:
    """The chunks of the data, counting (and telling) the passes over them."""

    def __init__(self, chunks: Any, tell: Any) -> None:
        self.chunks, self.tell, self.passes = chunks, tell, 0

    def __call__(self) -> Any:
        self.passes += 1
        self.tell(f"fitting: pass {self.passes} over the data (one per iteration)")
        return self.chunks()


def _source(args: argparse.Namespace, model: Any) -> tuple[Any, Any]:
    """The chunks of ``--data`` (a CSV file streamed, a native file read whole) and its read report (None for a
    stream: its pass's report, once read)."""
    from pathlib import Path

    from robotcal.apps._common import _max_position
    from robotcal.identification import type_of
    from robotcal.io import read_measurements, stream_csv

    options: dict[str, Any] = dict(joint_limits=args.joint_limits, drop_invalid=args.drop_invalid, max_position=_max_position(args),
                   length_unit=args.length_unit, angle_unit=args.angle_unit)  # fmt: skip
    cols: dict[str, Any] = dict(
        joints=_names(args.joints), position=_names(args.position), orientation=_names(args.orientation)
    )
    if Path(args.data).suffix.lower() != ".npz":
        return stream_csv(args.data, model, chunk=args.chunk_poses, spill=True, **cols, **options), None
    data, report = read_measurements(args.data, model, **cols, **options)
    if getattr(type_of(data), "kind", None) != "point":
        raise DataError(f"{args.data}: --chunk-poses fits a file of points; this one holds {report.blocks}")
    n, k = len(data), args.chunk_poses
    return (lambda: (data.subset(list(range(i, min(i + k, n)))) for i in range(0, n, k))), report


def streamed_identify(args: argparse.Namespace, out: Console) -> int:
    """``robotcal identify --chunk-poses N`` (see the module docstring); the exit status."""
    import json
    from pathlib import Path

    from robotcal.apps._progress import activity
    from robotcal.identification import identify_chunked
    from robotcal.io import write_folder

    need = _conflicts(args)
    if args.chunk_poses < 1 or need:
        raise DataError(
            f"--chunk-poses must be a positive number of poses, got {args.chunk_poses}"
            if args.chunk_poses < 1
            else "--chunk-poses streams a linear Gauss-Newton fit of named parameters in the robot's base frame; "
            "it needs " + "; ".join(need)
        )
    what = f"calibrating {Path(str(args.model)).stem}, {args.chunk_poses} poses at a time"
    with activity(out, what, **_shown(args)) as tell:
        tell("reading the robot")
        model = _robot(args, kinematic=True)
        chunks, report = _source(args, model)
        passes = _Passes(chunks, tell)
        try:
            fit = identify_chunked(model, passes, _fitted(model, args.params), chunk=args.chunk_poses,
                                   unidentifiable="error" if args.strict else "reduce")  # fmt: skip
        except DataError as e:
            where = f"{args.data}: "
            raise DataError(str(e) if str(e).startswith(where) else where + str(e)) from None
        doc, files = _documents(args, model, fit, report or chunks.report, passes.passes)
        tell("writing the result folder")
        write_folder(args.out, files, force=args.force)
    if args.json:
        print(json.dumps(doc, indent=2, allow_nan=False))
    elif not args.quiet:
        _print_streamed(doc, report or chunks.report, out)
        out.print(f"Wrote {args.out}: " + ", ".join([*doc["files"], "manifest.json"]), highlight=False)
    return EXIT_OK if doc["status"] == "converged" else EXIT_NOT_CONVERGED


def _documents(args: argparse.Namespace, model: Any, fit: Any, report: Any, passes: int) -> tuple[dict, dict]:
    """``result.json``'s document of the fit ``fit`` and the folder's files (bytes)."""
    import yaml

    from robotcal.io import json_bytes, model_to_dict
    from robotcal.params import ParameterSpace, select_names

    space = ParameterSpace.from_model(model)
    fitted = _fitted(model, args.params)
    held = [n for n in fitted if n not in fit.names]
    params = [
        {"name": n, "unit": space.units[space.index(n)], "nominal": float(space.nominal[space.index(n)]),
         "identified": float(v), "std": float(s)}
        for n, v, s in zip(fit.names, fit.identified[0], fit.std[0])
    ]  # fmt: skip
    n, status, iterations = int(report.used), fit.status[0], int(fit.iterations[0])
    warnings = [NO_HOLDOUT, NOT_RUN] + (
        [f"not identifiable from these poses: {', '.join(held)}, held at nominal"] if held else []
    )
    doc = {
        "status": status, "message": f"{status} after {iterations} iterations ({passes} passes over the data)",
        "model": model.name, "method": "gauss-newton, normal equations accumulated over chunks", "loss": "linear",
        "model_source": str(args.model), "data": str(args.data), "read": report.to_dict(),
        "streamed": {"chunk_poses": args.chunk_poses, "passes": passes, "poses": n},
        "quantities": ["position"], "parameters_asked": args.params, "parameters": params, "unidentifiable": held,
        "prior": {"rule": "off"},
        "frame": {"rule": "known", "held": select_names(model, "base"), "checked": False},
        "holdout": {"method": "none", "count": 0, "poses": 0},
        "fit_residuals": {"count": n, "rms_mm": float(fit.rms[0]) * 1e3},
        "iterations": iterations, "noise_sigma_m": float(fit.noise_sigma[0]),
        "warnings": warnings, "model_warnings": list(args.model_warnings), "files": list(STREAMED_FILES),
    }  # fmt: skip
    dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)
    calibrated = model.with_parameters(fit.parameters[0])
    files = {
        "result.json": json_bytes(doc),
        "calibrated.yaml": yaml.dump(model_to_dict(calibrated), Dumper=dumper, sort_keys=False).encode("utf-8"),
    }
    return doc, files


def _print_streamed(doc: dict, report: Any, out: Console) -> None:
    from robotcal.apps._printing import print_figures
    from robotcal.core import format_value

    s = doc["streamed"]
    out.print(
        f"[bold]{doc['model']}[/bold]: {doc['message']}, {s['chunk_poses']} poses a chunk; "
        f"{len(doc['parameters'])} parameters identified ({doc['parameters_asked']} and the tool point), "
        f"{len(doc['unidentifiable'])} held at nominal; {report.rows} rows read, {s['poses']} poses used, "
        f"{len(report.dropped)} dropped",
        highlight=False,
    )
    _print_dropped(report, out)
    rows = [(p["name"], format_value(p["identified"] - p["nominal"], p["unit"], ".4g", small=True),
             format_value(p["std"], p["unit"], ".3g", small=True)) for p in doc["parameters"]]  # fmt: skip
    print_figures(out, "Identified (change from nominal, standard error)", ("", "change", "std"), rows)
    out.print(
        f"Fit residuals of the {s['poses']} fitted poses: RMS {doc['fit_residuals']['rms_mm']:.4g} mm", highlight=False
    )
    for w in [*report.warnings, *doc["warnings"]]:
        _warn(out, cli_message(w))

"""The result bundle: one folder that holds a calibration, written and read by the library.

:func:`write_bundle` writes what ``robotcal identify`` writes, from a
:class:`~robotcal.workflow._calibrate.CalibrationResult` made anywhere (the command line or a
Python :func:`~robotcal.workflow._calibrate.calibrate` call):

* ``result.json``: :meth:`CalibrationResult.to_dict` with the accuracy-map summary and the
  file list (SI units; accuracy statistics in mm; no NaN or infinity);
* ``calibrated.yaml``, ``calibrated.urdf``, ``calibrated.xml``: the calibrated robot;
* ``frames_only.yaml``: the before model (nominal kinematics, fitted frames);
* ``report_data.npz``: the arrays the report plots;
* ``manifest.json``: every file's size and SHA-256.

The folder is written as a unit (:func:`robotcal.io._files.write_folder`): under a lock, into a
temporary sibling, then swapped into place, so it is always one complete result.
:func:`read_bundle` checks the manifest before anything else reads the folder; ``robotcal
validate`` and ``robotcal report`` refuse a folder whose files do not match it.
"""

from __future__ import annotations

import io
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml
from numpy.typing import NDArray

from robotcal.core import DataError, MissingExtraError, RobotcalWarning, current_limits
from robotcal.identification import is_data, measurement_model
from robotcal.io import (
    check_output_folder,
    json_bytes,
    load_model,
    model_from_bytes,
    model_to_dict,
    npz_arrays,
    npz_bytes,
    read_folder,
    read_member,
    strict_json,
    write_folder,
)
from robotcal.kinematics import marker_points
from robotcal.measure import Measurements
from robotcal.model import RobotModel
from robotcal.workflow._compliance import compliance_arrays
from robotcal.workflow._dynamic_arrays import dynamics_arrays
from robotcal.workflow._records import ResultSummary
from robotcal.workflow._result import CalibrationResult

if TYPE_CHECKING:  # imported inside bundle_files
    from robotcal.identification import AccuracyMap

RESULT_FILES = (
    "result.json",
    "calibrated.yaml",
    "frames_only.yaml",
    "calibrated.urdf",
    "calibrated.xml",
    "report_data.npz",
)
"""The files of a result bundle (besides ``manifest.json``)."""
OPTIONAL_FILES = ("calibrated.xml",)
"""The files that need an extra: without MuJoCo (the core install, no ``robotcal[sim]``) there is no
``calibrated.xml``, and ``result.json``'s warnings say so."""
ACCURACY_SAMPLES = 1000
"""Random configurations of the accuracy map."""
_NUMBER = (int, float)
RESULT_SCHEMA: dict[str, tuple[type | tuple[type, ...], bool]] = {
    "status": (str, True),
    "message": (str, True),
    "model": (str, True),
    "seed": (int, True),
    "iterations": (int, True),
    "quantities": (list, True),
    "parameters": (list, True),
    "unidentifiable": (list, True),
    "identifiability": (dict, True),
    "holdout": (dict, True),
    "poses": (dict, True),
    "residuals_m": (list, True),
    "correlation": (list, True),
    "high_correlations": (list, True),
    "cv_curve": (list, True),
    "warnings": (list, True),
    "files": (list, True),
    "read": (dict, False),
    "noise_sigmas": (dict, False),
    "fit_residuals": (dict, False),
    "registration": (dict, False),
    "device_frame": ((dict, type(None)), False),
    "accuracy_map": (dict, False),
    "model_source": ((str, type(None)), False),
    "data": ((str, type(None)), False),
}
"""The fields of ``result.json`` that ``validate`` and ``report`` read: type, and whether required
(an optional field may also be null)."""
REPORT_ARRAYS = {
    "heldout_before": 2,
    "heldout_after": 2,
    "fit_before": 2,
    "fit_after": 2,
    "accuracy_position": 2,
    "accuracy_std": 1,
}
"""The arrays of ``report_data.npz`` and their number of dimensions (2: a row per pose, x, y, z; the
residuals of distances and planes have fewer columns)."""
TRAJECTORY_ARRAYS = {"time": 1, "traj_measured": 2, "traj_before": 2, "traj_after": 2}
"""The optional arrays of a trajectory."""


def bundle_files(
    result: CalibrationResult,
    data: Any = None,
    *,
    sources: dict[str, Any] | None = None,
    accuracy_samples: int = ACCURACY_SAMPLES,
) -> tuple[dict[str, bytes], dict[str, Any]]:
    """The files of a bundle, as bytes, and the ``result.json`` document.

    Parameters
    ----------
    result : CalibrationResult
    data : Measurements, DistanceData, PlaneContacts, other registered data, or a list of them, optional
        The measurements that were calibrated from; points along a trajectory (with times, the
        first block that has points) add the paper-style trajectory plots to the report.
    sources : dict, optional
        Provenance merged into ``result.json``: ``model_source``, ``data`` (paths) and
        ``read`` (the reader's report, whose dropped rows and warnings the report shows), as
        the command line gives them: with the same ones, a bundle written from Python is the
        command line's, byte for byte, and so is its report.
    accuracy_samples : int
        Random configurations of the task-space accuracy map (seeded by ``result.seed``).
    """
    from robotcal.identification import accuracy_map
    from robotcal.io import gains_listed

    summary = result.to_dict(**(sources or {}))
    gained = gains_listed(result.calibrated)
    if gained:  # said once, in the result, instead of a warning per export
        summary["warnings"].append(
            f"calibrated.urdf and calibrated.xml leave out the encoder gains of joint(s) {gained}: URDF and MJCF "
            "cannot express a gain (their joints are the physical ones, (1 + gain) times the reading); "
            "calibrated.yaml keeps them"
        )
    amap = accuracy_map(result.model, result.result, accuracy_samples, seed=result.seed)
    summary["accuracy_map"] = amap.to_dict()
    arrays = _report_arrays(result, amap, data) | compliance_arrays(result, data, summary)  # a compliance family's map
    arrays |= dynamics_arrays(result, data, summary)  # a dynamic identification's held-out torques
    return _files(result, summary, arrays), summary


def _report_arrays(result: CalibrationResult, amap: AccuracyMap, data: Any) -> dict[str, NDArray[Any]]:
    """The arrays of ``report_data.npz``: the held-out errors and fit residuals before and after, (n, 3), m; the
    accuracy map ``amap`` (its positions and standard errors); and along a trajectory in ``data`` (with times),
    the times, s, and the measured, frames-only and calibrated points, (n, 3), m, in time order."""
    arrays: dict[str, NDArray[Any]] = {
        "heldout_before": result.heldout_errors[0],
        "heldout_after": result.heldout_errors[1],
        "fit_before": result.before.residuals[:, :3],
        "fit_after": result.result.residuals[:, :3],
        "accuracy_position": amap.position,
        "accuracy_std": amap.std,
    }
    traj = _trajectory(result.model, data)
    if traj is not None and traj.time is not None:  # a trajectory (its times always set): the paper-style plots
        order = np.argsort(traj.time)
        mk = None if traj.marker is None else traj.marker[order]
        cov = traj.subset(order).covariate_values
        arrays.update(
            time=traj.time[order],
            traj_measured=traj.position[order],
            traj_before=marker_points(result.before_model, traj.q[order], mk, covariates=cov),
            traj_after=marker_points(result.calibrated, traj.q[order], mk, covariates=cov),
        )
    return arrays


def _files(result: CalibrationResult, summary: dict[str, Any], arrays: dict[str, NDArray[Any]]) -> dict[str, bytes]:
    """The bundle's files, as bytes: ``result.json`` of ``summary`` (whose ``files`` it sets, and whose warnings
    say when MuJoCo is missing for ``calibrated.xml``), the models and ``report_data.npz`` of ``arrays``."""
    from robotcal.io import format_losses, urdf_string

    mjcf_string = _mjcf_writer(summary["warnings"])
    if mjcf_string is not None and _unsimulable(result.calibrated, summary["warnings"]):
        mjcf_string = None
    summary["files"] = [f for f in RESULT_FILES if mjcf_string or f not in OPTIONAL_FILES]
    for fmt, name in (("URDF", "calibrated.urdf"), ("MJCF", "calibrated.xml")):  # drive terms a format cannot hold
        if name in summary["files"]:
            summary["warnings"] += [
                f"{name}: {x}; calibrated.yaml keeps them" for x in format_losses(result.calibrated, fmt)
            ]
    dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)  # libyaml when there: the same text, faster
    dump = lambda m: yaml.dump(model_to_dict(m), Dumper=dumper, sort_keys=False).encode("utf-8")  # noqa: E731
    with warnings.catch_warnings():  # the gains they cannot hold are in the result's warnings
        warnings.simplefilter("ignore", RobotcalWarning)
        urdf, mjcf = urdf_string(result.calibrated), mjcf_string and mjcf_string(result.calibrated)
    files = {
        "result.json": json_bytes(ResultSummary.from_dict(summary).to_dict()),  # the record's document, as read back
        "calibrated.yaml": dump(result.calibrated),
        "frames_only.yaml": dump(result.before_model),
        "calibrated.urdf": urdf.encode("utf-8"),
        "calibrated.xml": (mjcf or "").encode("utf-8"),
        "report_data.npz": npz_bytes(arrays),
    }
    return {k: v for k, v in files.items() if k in summary["files"]}


def _trajectory(model: RobotModel, data: Any) -> Measurements | None:
    """The measured points along a trajectory (with times) of the first block whose model has points, or None."""
    for block in data if isinstance(data, list) else [data]:
        points = measurement_model(model, block, checked=False).points if is_data(block) else None
        if points is not None:
            return points if points.time is not None else None
    return None


def _unsimulable(model: RobotModel, notes: list[str]) -> bool:
    """Whether the calibrated robot holds identified dynamic parameters that are no rigid body's (then
    ``calibrated.xml`` is not written, and a note says why)."""
    kept = next((dict(f.values) for f in model.families if f.kind == "inertia"), {})
    links = [j.name for i, j in enumerate(model.joints) if j.inertial is None and f"m{i + 1}" in kept]
    if links:
        notes.append(
            f"calibrated.xml is not written: the identified dynamic parameters of joint(s) {', '.join(links)} are no "
            "rigid body's (robotcal.identification.physical_fit gives consistent ones)"
        )
    return bool(links)


def _mjcf_writer(notes: list[str]) -> Callable[[RobotModel], str] | None:
    """:func:`robotcal.io.mjcf_string`, or None (with a warning) when MuJoCo is not installed."""
    try:
        from robotcal.io import mjcf_string
    except MissingExtraError as e:
        notes.append(f"calibrated.xml is not written: {e}")
        return None
    return mjcf_string


def write_bundle(
    result: CalibrationResult,
    folder: str | Path,
    data: Any = None,
    *,
    sources: dict[str, Any] | None = None,
    force: bool = False,
    accuracy_samples: int = ACCURACY_SAMPLES,
) -> dict[str, Any]:
    """Write the result folder of a calibration as a unit; returns the ``result.json`` document.

    Parameters
    ----------
    result : CalibrationResult
    folder : str or Path
        The result folder. It must not exist, be empty, or (with ``force``) hold a result.
    data, sources, accuracy_samples
        See :func:`bundle_files`.
    force : bool
        Replace a folder that holds a result already.

    Raises
    ------
    robotcal.io._files.OutputError
        The folder cannot be written (a file, read-only, holds a result without ``force``,
        not empty, locked by another run, full disk); the old folder is then left as it was.
    """
    check_output_folder(folder, force)  # before the accuracy map and the exports
    files, summary = bundle_files(result, data, sources=sources, accuracy_samples=accuracy_samples)
    write_folder(folder, files, force=force)
    return summary


@dataclass(frozen=True, kw_only=True)
class Bundle:
    """A result folder, checked against its manifest.

    Attributes
    ----------
    folder : Path
    summary : ResultSummary
        ``result.json``, read by attribute (:meth:`ResultSummary.to_dict` gives the document).
    manifest : dict
        ``manifest.json``.
    arrays : dict of str to ndarray
        ``report_data.npz``.
    """

    folder: Path
    summary: ResultSummary
    manifest: dict[str, Any]
    arrays: dict[str, NDArray[Any]] = field(default_factory=dict)
    models: dict[str, RobotModel] = field(default_factory=dict, repr=False)

    @property
    def result_id(self) -> str:
        """SHA-256 of ``result.json``: names this result in files derived from it."""
        return str(self.manifest["files"]["result.json"]["sha256"])

    @property
    def calibrated(self) -> RobotModel:
        """The calibrated robot (``calibrated.yaml``, as it matched the manifest)."""
        return self.models.get("calibrated.yaml") or load_model(self.folder / "calibrated.yaml")

    @property
    def before(self) -> RobotModel:
        """The frames-only before model (``frames_only.yaml``, as it matched the manifest)."""
        return self.models.get("frames_only.yaml") or load_model(self.folder / "frames_only.yaml")

    def validation(self) -> dict[str, Any] | None:
        """``validation.json`` of this result, if one was written for it (else None): :func:`read_validation`."""
        return read_validation(self.folder, self.result_id)


def read_validation(folder: Path, result_id: str) -> dict[str, Any] | None:
    """``folder/validation.json`` when it was written for the result whose ``result.json`` has SHA-256
    ``result_id`` (else None).

    Raises
    ------
    DataError
        A ``validation.json`` that is not a regular file, too large, not JSON, or not a
        validation (naming the file); one of another result is ignored (None).
    """
    p = folder / "validation.json"
    raw = read_member(folder, "validation.json", current_limits().max_data_bytes, "validation file")
    if raw is None:
        return None
    doc = strict_json(raw, p)
    if not isinstance(doc, dict) or not isinstance(doc.get("result_sha256"), str):
        raise DataError(f'{p}: not a robotcal validation (no "result_sha256")')
    if doc["result_sha256"] != result_id:
        return None
    for key, kind in (("poses", int), ("before_mm", dict), ("after_mm", dict), ("verdict", str)):
        if not isinstance(doc.get(key), kind) or isinstance(doc.get(key), bool):
            raise DataError(f"{p}: field {key!r} is missing or not {_TYPE_WORDS.get(kind, kind.__name__)}")
    return doc


_TYPE_WORDS = {str: "a string", int: "an integer", dict: "an object", list: "a list", float: "a number"}


def _type_word(kind: type | tuple[type, ...]) -> str:
    kinds = kind if isinstance(kind, tuple) else (kind,)
    return " or ".join(_TYPE_WORDS.get(k, "null") for k in kinds)


def check_result_document(doc: Any, path: str | Path) -> dict[str, Any]:
    """Refuse a ``result.json`` whose fields are not those ``validate`` and ``report`` read.

    Raises
    ------
    DataError
        One line naming the file and the field.
    """
    if not isinstance(doc, dict):
        raise DataError(f"{path}: not a robotcal result (a JSON {type(doc).__name__}, not an object)")
    for key, (kind, required) in RESULT_SCHEMA.items():
        if key not in doc:
            if required:
                raise DataError(f"{path}: field {key!r} is missing: not a robotcal result")
            continue
        v = doc[key]
        if v is None and not required:
            continue
        if isinstance(v, bool) or not isinstance(v, kind):
            raise DataError(f"{path}: field {key!r} is {type(v).__name__}, not {_type_word(kind)}")
    for key in ("quantities", "warnings", "unidentifiable", "files"):
        if not all(isinstance(x, str) for x in doc[key]):
            raise DataError(f"{path}: field {key!r} is not a list of strings")
    for i, p in enumerate(doc["parameters"]):
        if not (isinstance(p, dict) and isinstance(p.get("name"), str)) or not all(
            isinstance(p.get(k), _NUMBER) and not isinstance(p.get(k), bool) for k in ("nominal", "identified")
        ):
            raise DataError(f"{path}: parameters[{i}] is not a parameter (name, nominal, identified)")
    if not isinstance(doc["holdout"].get("method"), str):
        raise DataError(f"{path}: field 'holdout' has no method")
    for key in ("used", "held_out", "dropped"):
        if not isinstance(doc["poses"].get(key), list):
            raise DataError(f"{path}: field 'poses' has no list {key!r}")
    return doc


def _check_arrays(arrays: dict[str, NDArray[Any]], path: Path) -> None:
    """Refuse report arrays that are missing, of the wrong shape, or not finite numbers."""
    optional = TRAJECTORY_ARRAYS if "time" in arrays else {}
    for key, ndim in {**REPORT_ARRAYS, **optional}.items():
        a = arrays.get(key)
        if a is None:
            raise DataError(f"{path}: array {key!r} is missing")
        residuals = key.startswith(("heldout_", "fit_"))  # 1 column for a distance, one per joint for torques
        if (
            a.dtype.kind not in "fi"
            or a.ndim != ndim
            or (ndim == 2 and not (a.shape[1] >= 1 if residuals else a.shape[1] == 3))
        ):
            raise DataError(
                f"{path}: array {key!r} is {a.dtype} of shape {a.shape}, not numbers of {ndim} dimensions"
                + (f" with {'1 or more' if residuals else 3} columns" if ndim == 2 else "")
            )
        if not np.isfinite(a).all():
            raise DataError(f"{path}: array {key!r} holds NaN or infinity")


def read_bundle(folder: str | Path) -> Bundle:
    """Read a result folder after checking every file against its manifest.

    Raises
    ------
    DataError
        No folder, no manifest, or files that do not match it (see
        :func:`robotcal.io._files.verify_folder`), or a manifest without the bundle's files (a
        streamed result's folder, :func:`robotcal.workflow.read_result`, is named as one).
    """
    folder = Path(folder)
    return bundle_of(folder, *read_folder(folder))


def streamed_document(folder: Path, contents: dict[str, bytes]) -> dict[str, Any] | None:
    """``result.json`` of a streamed result (``robotcal identify --chunk-poses``, its ``streamed`` object) among
    a folder's checked ``contents``; None for any other folder."""
    raw = contents.get("result.json")
    if raw is None or b'"streamed"' not in raw:  # no need to parse the document of a full result
        return None
    doc = strict_json(raw, folder / "result.json")
    return doc if isinstance(doc, dict) and isinstance(doc.get("streamed"), dict) else None


def bundle_of(folder: Path, manifest: dict[str, Any], contents: dict[str, bytes]) -> Bundle:
    """The :class:`Bundle` of a folder's checked ``manifest`` and file ``contents`` (:func:`read_bundle`)."""
    missing = [f for f in RESULT_FILES if f not in manifest["files"] and f not in OPTIONAL_FILES]
    if missing and streamed_document(folder, contents) is not None:
        raise DataError(
            f"{folder}: a streamed result (robotcal identify --chunk-poses) holds result.json and calibrated.yaml, "
            f"not {', '.join(missing)}, which read_bundle() (and robotcal compensate) needs: calibrate without --chunk-poses for them (robotcal "
            "validate and robotcal report read a streamed result as it is)"
        )
    if missing:
        raise DataError(f"{folder}: the manifest does not list {', '.join(missing)}: not a robotcal identify result")
    # the bytes that matched the manifest, not the files read again
    doc = check_result_document(strict_json(contents["result.json"], folder / "result.json"), folder / "result.json")
    try:
        summary = ResultSummary.from_dict(doc)
    except (KeyError, TypeError, ValueError, AttributeError) as e:
        raise DataError(
            f"{folder / 'result.json'}: a field is malformed ({type(e).__name__}: {' '.join(str(e).split())[:120]})"
        ) from None
    npz = folder / "report_data.npz"
    arrays = npz_arrays(
        io.BytesIO(contents["report_data.npz"]), str(npz), current_limits(), "robotcal report data file"
    )
    _check_arrays(arrays, npz)
    models = {n: model_from_bytes(contents[n], str(folder / n)) for n in ("calibrated.yaml", "frames_only.yaml")}
    return Bundle(folder=folder, summary=summary, manifest=manifest, arrays=arrays, models=models)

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
import json
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray

from robotcal.core._errors import DataError, RobotcalWarning
from robotcal.io._files import json_bytes, npz_bytes, read_folder, write_folder
from robotcal.io._yaml import load_model, model_to_dict
from robotcal.kinematics._chain import marker_points
from robotcal.measure._measurements import Measurements
from robotcal.model._robot import RobotModel
from robotcal.workflow._calibrate import CalibrationResult

RESULT_FILES = (
    "result.json",
    "calibrated.yaml",
    "frames_only.yaml",
    "calibrated.urdf",
    "calibrated.xml",
    "report_data.npz",
)
"""The files of a result bundle (besides ``manifest.json``)."""
ACCURACY_SAMPLES = 1000
"""Random configurations of the accuracy map."""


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
    data : Measurements, DistanceData, PlaneContacts or a list of them, optional
        The measurements that were calibrated from; points along a trajectory (with times) add
        the paper-style trajectory plots to the report (the other kinds add nothing).
    sources : dict, optional
        Provenance merged into ``result.json``: ``model_source``, ``data`` (paths) and
        ``read`` (the reader's report, whose dropped rows and warnings the report shows), as
        the command line gives them: with the same ones, a bundle written from Python is the
        command line's, byte for byte, and so is its report.
    accuracy_samples : int
        Random configurations of the task-space accuracy map (seeded by ``result.seed``).
    """
    from robotcal.identification._uncertainty import accuracy_map
    from robotcal.io._mjcf import mjcf_string
    from robotcal.io._urdf import urdf_string
    from robotcal.io._yaml import gains_listed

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
    arrays: dict[str, NDArray[Any]] = {
        "heldout_before": result.heldout_errors[0],
        "heldout_after": result.heldout_errors[1],
        "fit_before": result.before.residuals[:, :3],
        "fit_after": result.result.residuals[:, :3],
        "accuracy_position": amap.position,
        "accuracy_std": amap.std,
    }
    if isinstance(data, Measurements) and data.time is not None:  # a trajectory: the paper-style plots
        order = np.argsort(data.time)
        mk = None if data.marker is None else data.marker[order]
        arrays.update(
            time=data.time[order],
            traj_measured=data.position[order],
            traj_before=marker_points(result.before_model, data.q[order], mk),
            traj_after=marker_points(result.calibrated, data.q[order], mk),
        )
    summary["files"] = list(RESULT_FILES)
    dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)  # libyaml when there: the same text, faster
    dump = lambda m: yaml.dump(model_to_dict(m), Dumper=dumper, sort_keys=False).encode("utf-8")  # noqa: E731
    with warnings.catch_warnings():  # the gains they cannot hold are in the result's warnings
        warnings.simplefilter("ignore", RobotcalWarning)
        urdf, mjcf = urdf_string(result.calibrated), mjcf_string(result.calibrated)
    files = {
        "result.json": json_bytes(summary),
        "calibrated.yaml": dump(result.calibrated),
        "frames_only.yaml": dump(result.before_model),
        "calibrated.urdf": urdf.encode("utf-8"),
        "calibrated.xml": mjcf.encode("utf-8"),
        "report_data.npz": npz_bytes(arrays),
    }
    return files, summary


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
    files, summary = bundle_files(result, data, sources=sources, accuracy_samples=accuracy_samples)
    write_folder(folder, files, force=force)
    return summary


@dataclass(frozen=True)
class Bundle:
    """A result folder, checked against its manifest.

    Attributes
    ----------
    folder : Path
    summary : dict
        ``result.json``.
    manifest : dict
        ``manifest.json``.
    arrays : dict of str to ndarray
        ``report_data.npz``.
    """

    folder: Path
    summary: dict[str, Any]
    manifest: dict[str, Any]
    arrays: dict[str, NDArray[Any]] = field(default_factory=dict)

    @property
    def result_id(self) -> str:
        """SHA-256 of ``result.json``: names this result in files derived from it."""
        return str(self.manifest["files"]["result.json"]["sha256"])

    @property
    def calibrated(self) -> RobotModel:
        """The calibrated robot (``calibrated.yaml``)."""
        return load_model(self.folder / "calibrated.yaml")

    @property
    def before(self) -> RobotModel:
        """The frames-only before model (``frames_only.yaml``)."""
        return load_model(self.folder / "frames_only.yaml")

    def validation(self) -> dict[str, Any] | None:
        """``validation.json`` of this result, if one was written for it (else None)."""
        p = self.folder / "validation.json"
        try:
            doc = json.loads(p.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None
        return doc if isinstance(doc, dict) and doc.get("result_sha256") == self.result_id else None


def read_bundle(folder: str | Path) -> Bundle:
    """Read a result folder after checking every file against its manifest.

    Raises
    ------
    DataError
        No folder, no manifest, or files that do not match it (see
        :func:`robotcal.io._files.verify_folder`), or a manifest without the bundle's files.
    """
    folder = Path(folder)
    manifest, contents = read_folder(folder)
    missing = [f for f in RESULT_FILES if f not in manifest["files"]]
    if missing:
        raise DataError(f"{folder}: the manifest does not list {', '.join(missing)}: not a robotcal identify result")
    try:  # the bytes that matched the manifest, not the files read again
        summary = json.loads(contents["result.json"].decode("utf-8"))
        with np.load(io.BytesIO(contents["report_data.npz"]), allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError) as e:
        raise DataError(f"{folder}: result files not readable ({e})") from None
    return Bundle(folder, summary, manifest, arrays)

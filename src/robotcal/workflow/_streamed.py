"""A streamed result folder (``robotcal identify --chunk-poses``), read for ``validate`` and ``report``.

The streamed fit (:mod:`robotcal.apps._streamed`, :func:`robotcal.identification.identify_chunked`)
writes ``result.json`` and ``calibrated.yaml`` only: it holds no poses out, fits no frames-only
model and writes no report arrays. :func:`read_result` reads either kind of folder, after the same
manifest check as :func:`~robotcal.workflow.read_bundle`: a full result is a
:class:`~robotcal.workflow.Bundle`, a streamed one a :class:`StreamedResult`, whose *before* model
is the nominal robot (the calibrated one with every fitted parameter back at its nominal value,
from ``result.json``'s ``parameters``): the data were taken in the robot's base frame, so there is
no frame to fit first. What a streamed fit does not compute is listed in :data:`NOT_COMPUTED`, which
the report and ``validate`` state.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from robotcal.core import DataError
from robotcal.io import model_from_bytes, read_folder
from robotcal.model import RobotModel
from robotcal.workflow._bundle import Bundle, bundle_of, read_validation, streamed_document

NOT_COMPUTED = (
    "held-out accuracy: no poses were held out (the fit's RMS is that of the fitted poses); validate the "
    "calibrated model on other poses (robotcal validate)",
    "a frames-only model: the before model of a validation is the nominal robot",
    "a device frame: the data were taken to be in the robot's base frame, without identify's known-frame check",
    "the identifiability analysis and the parameters' correlations (only what the poses could not determine "
    "is listed, held at nominal)",
    "the data's extent and the fitted robot's plausibility checks",
    "the residuals per pose, their outlier flags and the task-space accuracy map (no report_data.npz)",
    "a prior: the fit is plain least squares (--prior off)",
)
"""What a streamed fit does not compute that ``identify``'s full result holds."""
BEFORE_NOMINAL = (
    "the before model is the nominal robot (a streamed fit fits no frames-only model): the calibrated one with "
    "every fitted parameter at its nominal value"
)
"""How ``validate`` names the before model of a streamed result."""


@dataclass(frozen=True, kw_only=True)
class StreamedResult:
    """A streamed result folder (``identify --chunk-poses``), checked against its manifest.

    Attributes
    ----------
    folder : Path
    document : dict
        ``result.json`` (SI; ``parameters``: name, unit, nominal, identified, std).
    manifest : dict
        ``manifest.json``.
    calibrated, before : RobotModel
        ``calibrated.yaml``, and the nominal robot (the fitted parameters at their nominal values).
    """

    folder: Path
    document: Mapping[str, Any]
    manifest: Mapping[str, Any]
    calibrated: RobotModel
    before: RobotModel

    @property
    def result_id(self) -> str:
        """SHA-256 of ``result.json``: names this result in files derived from it."""
        return str(self.manifest["files"]["result.json"]["sha256"])

    @property
    def quantities(self) -> tuple[str, ...]:
        """What was fitted: tool positions."""
        return ("position",)

    def validation(self) -> dict[str, Any] | None:
        """``validation.json`` of this result, if one was written for it (else None)."""
        return read_validation(self.folder, self.result_id)


def read_result(folder: str | Path) -> Bundle | StreamedResult:
    """A result folder of either kind: identify's full :class:`~robotcal.workflow.Bundle`, or a
    :class:`StreamedResult` (``identify --chunk-poses``), each file checked against the manifest.

    Raises
    ------
    DataError
        As :func:`~robotcal.workflow.read_bundle`; for a streamed result, a ``result.json`` whose
        ``parameters`` are not the calibrated model's (naming the parameter).
    """
    folder = Path(folder)
    manifest, contents = read_folder(folder)
    doc = streamed_document(folder, contents)
    if doc is None or "report_data.npz" in manifest["files"]:
        return bundle_of(folder, manifest, contents)
    if "calibrated.yaml" not in manifest["files"]:
        raise DataError(f"{folder}: the manifest of this streamed result does not list calibrated.yaml")
    calibrated = model_from_bytes(contents["calibrated.yaml"], str(folder / "calibrated.yaml"))
    before = _nominal(calibrated, doc.get("parameters"), folder / "result.json")
    return StreamedResult(folder=folder, document=doc, manifest=manifest, calibrated=calibrated, before=before)


def _nominal(calibrated: RobotModel, params: Any, path: Path) -> RobotModel:
    """``calibrated`` with the parameters of ``result.json`` (``params``) at their nominal values.

    Each is moved by its nominal minus identified value: a tool point's correction is folded into
    the written tool transform (its parameter reads 0 there), so moving it by the opposite
    translation gives the nominal tool back (the streamed fit fits no tool rotation)."""
    current = dict(zip(calibrated.parameter_names, calibrated.parameters))
    names = set(current)
    if not isinstance(params, list):
        raise DataError(f"{path}: field 'parameters' is missing or not a list")
    values = {}
    for i, p in enumerate(params):
        ok = isinstance(p, dict) and isinstance(p.get("name"), str)
        pair = (p.get("nominal"), p.get("identified")) if ok else (None, None)
        if not ok or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in pair):
            raise DataError(f"{path}: parameters[{i}] is not a parameter (name, nominal, identified)")
        if p["name"] not in names:
            raise DataError(f"{path}: parameters[{i}] names {p['name']!r}, which calibrated.yaml's robot does not have")
        values[p["name"]] = float(current[p["name"]]) + float(pair[0]) - float(pair[1])  # type: ignore[arg-type]
    return calibrated.with_parameters(values)

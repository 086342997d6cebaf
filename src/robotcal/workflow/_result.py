"""The calibration record: :class:`CalibrationResult`, its ``result.json`` document, and the position
errors of a model on point measurements."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robotcal.core import matrix_to_rpy
from robotcal.identification import IdentificationResult, Registration
from robotcal.kinematics import compile_chain, compliance_summary, marker_points
from robotcal.measure import Measurements
from robotcal.model import RobotModel
from robotcal.validation import Plausibility, error_stats
from robotcal.workflow._records import Holdout, Poses


def position_errors(model: RobotModel, fit: IdentificationResult | None, data: Measurements) -> NDArray[np.float64]:
    """Model minus measured positions, (N, 3), m (each row's marker): of ``model`` as ``fit`` left it
    (its robot parameters, device frame and markers), or of ``model`` itself (``fit`` None)."""
    cov = data.covariate_values
    if fit is None:
        return marker_points(model, data.q, data.marker, covariates=cov) - data.position
    space, phi = fit.calibration_vector(model)
    return marker_points(compile_chain(model, space), data.q, data.marker, phi, covariates=cov) - data.position


@dataclass(frozen=True, kw_only=True)
class CalibrationResult:
    """Outcome of :func:`calibrate`.

    Attributes
    ----------
    model : RobotModel
        The registered starting model: the nominal one seen from the device.
    result : IdentificationResult
        The final fit (parameters relative to ``model``).
    before : IdentificationResult
        The frames-only fit (the "before" model).
    registration : Registration
        The closed-form device frame and tool point; with ``register_frames=False``, the
        identity frame and a zero tool point, with the RMS distance of the nominal model to
        the fit data (never NaN).
    parameters_asked : str
        The parameter specification asked for (``auto`` or names).
    cv_curve : list of dict
        With ``auto``: each candidate set's size, names and cross-validated RMS (mm).
    holdout : Holdout
        The method (``holdout``, ``K-fold cross-validation`` or ``none``) and, unless it is
        ``none``, the comparison of :func:`robotcal.validation._compare.compare_errors` (``count``,
        ``poses``, ``before`` and ``after`` with ``rms_ci95``, ``difference`` and ``verdict``, mm),
        per block with several (``blocks``).
    poses : Poses
        Indices of the poses used for the fit and held out, with the outlier flags.
    warnings : list of str
    """

    model: RobotModel
    result: IdentificationResult
    before: IdentificationResult
    registration: Registration
    parameters_asked: str
    cv_curve: list[dict[str, Any]] = field(default_factory=list)
    holdout: Holdout = field(default_factory=lambda: Holdout(method="none"))
    poses: Poses = field(default_factory=lambda: Poses.from_dict({"used": [], "held_out": []}))
    warnings: list[str] = field(default_factory=list)
    heldout_errors: tuple[NDArray[np.float64], NDArray[np.float64]] = field(
        default_factory=lambda: (np.zeros((0, 3)), np.zeros((0, 3)))
    )
    """Per-pose held-out position errors (before, after), each (n, 3), m."""
    registered: bool = True
    """Whether the device frame and tool point were registered in closed form."""
    seed: int = 0
    """The seed of the split, the folds and the intervals."""
    scale_length: str | None = None
    """Plane contacts alone: the length held at nominal to fix the scale, when the parameters asked
    for fixed none (:func:`robotcal.identification._planes.scale_length`), else None."""
    frame: dict[str, Any] = field(default_factory=lambda: {"rule": "fit"})
    """The frame rule (``rule``: ``fit`` or ``known``, with ``meaning``), the frame parameters ``held``, the
    check of ``known`` (``check``: ``passed``, figures, ``message``) and the frames-only model against the
    nominal one on the held-out poses (``frames_vs_nominal``, a :func:`compare_errors` comparison)."""
    written: dict[str, Any] = field(default_factory=dict)
    """Which model was written (``model``: ``calibrated`` or ``frames-only``), why (``reason``), and whether
    the fallback was allowed (``fallback``)."""
    rejected: IdentificationResult | None = None
    """The calibrated fit that the fallback set aside (None when it is :attr:`result`)."""
    plausibility: Plausibility | None = None
    """What :func:`robotcal.validation._plausible.check_fit` found; None until it ran, and for a plausible fit
    no trace in ``result.json``."""

    @property
    def frame_failed(self) -> bool:
        """``frame="known"`` and the data plainly not in the base frame (see :data:`KNOWN_FRAME_LIMIT_M`)."""
        return (self.frame.get("check") or {}).get("passed") is False

    @property
    def status(self) -> str:
        """``implausible`` when the plausibility checks found a problem, else the fit's status."""
        return "implausible" if self.plausibility is not None and self.plausibility.implausible else self.result.status

    @property
    def message(self) -> str:
        """The plausibility findings, else the fit's message."""
        p = self.plausibility
        return p.message if p is not None and p.implausible else self.result.message

    @property
    def quantities(self) -> tuple[str, ...]:
        """What was fitted: ``('position',)`` or ``('position', 'orientation')``."""
        return tuple(self.result.quantities)

    @property
    def noise_sigmas(self) -> dict[str, float]:
        """Noise level per fitted quantity, SI (m, rad); a level that is not finite is left out (JSON has no NaN)."""
        return {k: float(v) for k, v in self.result.noise_sigmas.items() if np.isfinite(v)}

    @property
    def fit_residuals(self) -> dict[str, Any]:
        """Statistics of the fit residuals (the poses that were fitted), before and after, mm."""
        return {
            "label": "fit residuals (the fitted poses themselves: optimistic, not an accuracy)",
            "count": int(len(self.result.residuals)),
            "before_mm": error_stats(self.before.residuals[:, :3]),
            "after_mm": error_stats(self.result.residuals[:, :3]),
        }

    @property
    def calibrated(self) -> RobotModel:
        """The calibrated robot, with its identified base and tool frames."""
        return self.result.calibrated_model(self.model)

    @property
    def before_model(self) -> RobotModel:
        """Nominal kinematics with the fitted base and tool frames."""
        return self.before.calibrated_model(self.model)

    @property
    def device_frame(self) -> dict[str, Any] | None:
        """Where the device sees the robot after the fit, or None when no block measured points.

        ``xyz_m`` and ``rpy_deg`` of the transform from the nominal model's world frame to the
        device's (the closed-form registration, then the fitted ``base_*``); ``fitted``: the
        ``base_*`` the fit determined; ``held``: those it held at the registration's value
        (another parameter stands for them, such as ``theta1`` for ``base_rz``).
        """
        if "position" not in self.quantities:
            return None
        D = self.calibrated.base @ np.linalg.solve(self.model.base, self.registration.base)
        frame = [n for n in self.model.setup_names[:6]]
        return {
            "xyz_m": D[:3, 3].tolist(),
            "rpy_deg": np.degrees(matrix_to_rpy(D[:3, :3])).tolist(),
            "fitted": [n for n in frame if n in self.result.names],
            "held": [n for n in frame if n not in self.result.names],
        }

    def to_dict(self, **extra: Any) -> dict[str, Any]:
        """The ``result.json`` document (SI units; accuracy statistics in mm); ``extra`` is merged in.

        ``read=`` (a reader's :meth:`~robotcal.io._datafiles.ReadReport.to_dict`) also puts its
        dropped rows in ``poses`` and its warnings first in ``warnings``; ``model_warnings=``
        (the robot reader's notes and warnings) go before them."""
        r = self.result
        report = r.identifiability
        assert report is not None  # identify() always reports it
        read = extra.get("read") or {}
        reg = {**self.registration.to_dict(), "registered": self.registered}
        p = self.plausibility
        judged = {"plausibility": p.to_dict()} if p is not None and p.implausible else {}  # a plausible fit: no trace
        return {
            "status": self.status,
            "message": self.message,
            **judged,
            "model": self.model.name,
            "method": r.method,
            "loss": r.loss,
            "model_source": None,
            "data": None,
            "read": None,
            "seed": self.seed,
            "quantities": list(self.quantities),
            "noise_sigmas": self.noise_sigmas,
            **({"exact_quantities": r.exact_quantities} if r.exact_quantities else {}),  # weighted at their floor
            "parameters_asked": self.parameters_asked,
            "parameters": self._parameter_rows(),
            "prior": r.prior,
            # an added family's settings shape the fit (the drift's covariate and reference)
            **({"model_families": [f.to_doc() for f in self.model.families]} if self.model.families else {}),
            "unidentifiable": r.unidentifiable,
            "identifiability": {
                **report.to_dict(),
                "condition_number": r.condition_number if np.isfinite(r.condition_number) else None,
            },
            "holdout": self.holdout.to_dict(),
            "fit_residuals": self.fit_residuals,
            "cv_curve": self.cv_curve,
            "registration": reg,
            "device_frame": self.device_frame,
            "iterations": r.iterations,
            "noise_sigma_m": float(r.noise_sigma) if np.isfinite(r.noise_sigma) else None,
            **({"noise_sigma_rule": r.noise_sigma_rule} if r.noise_sigma_rule else {}),
            "high_correlations": [{"a": a, "b": b, "correlation": x} for a, b, x in r.high_correlations()],
            "correlation": r.correlation.tolist(),
            "poses": self._poses_read(read).to_dict(),
            "residuals_m": r.residuals.tolist(),
            "history": [vars(h) for h in r.history],
            "base_set_rounds": list(r.base_set_rounds),
            "scale_length": self.scale_length,
            "frame": self.frame,
            "model_written": self.written,
            **({"compliance": compliance_summary(self.calibrated)} if compliance_summary(self.model) else {}),
            # what the robot's and the data's readers accepted (the chain chosen, an inertia left out), first
            "warnings": list(extra.get("model_warnings", [])) + list(read.get("warnings", [])) + list(self.warnings),
            **extra,
        }

    def _parameter_rows(self) -> list[dict[str, Any]]:
        """The ``parameters`` of ``result.json``: each fitted one's name, unit, nominal and identified values and
        standard error (SI), and what it ``stands_for`` when that differs from its name."""
        r = self.result
        nominal, names = self.model.parameters, set(self.model.parameter_names)
        return [
            {
                "name": n,
                "unit": u,
                "nominal": float(nominal[self.model.parameter_index(n)]) if n in names else float(a),
                "identified": float(v),
                "std": float(s),
            }
            | ({"stands_for": r.stands_for(n)} if r.stands_for(n) != n else {})
            for n, u, v, s, a in zip(r.names, r.units, r.identified, r.std, r.initial)
        ]

    def _poses_read(self, read: dict[str, Any]) -> Poses:
        """:attr:`poses` with the fit's outlier scores, and the rows the reader dropped (``read``'s ``dropped``)
        unless the record already holds them."""
        dropped = self.poses.dropped if self.poses.dropped is not None else tuple(read.get("dropped", []))
        return replace(self.poses, dropped=dropped, outlier_scores=tuple(self.result.outlier_scores.tolist()))

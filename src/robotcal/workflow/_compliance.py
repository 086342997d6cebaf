"""What a calibration with joint compliance predicts, for the result bundle and its report.

Over the workspace (seeded random configurations), the calibrated model's predicted tool
deflection, ``|p(q) - p_rigid(q)|`` with ``p_rigid`` the same model with every compliance 0;
and on the held-out poses, what is left when compliance is ignored: the held-out errors of that
rigid model, ``e_after - (p - p_rigid)`` (errors are model minus measured, in the data's frame).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from robotcal.identification import type_of
from robotcal.kinematics import Compliance, candidate_poses, marker_points
from robotcal.model import RobotModel
from robotcal.workflow._result import CalibrationResult

DEFLECTION_SAMPLES = 400
"""Random configurations of the deflection map (seeded by the result's seed)."""


def _rigid(model: RobotModel) -> RobotModel:
    fam = next(f for f in model.families if isinstance(f, Compliance))
    return model.with_parameters({p.name: 0.0 for p in fam.params(model)})


def _stats_mm(e: NDArray[np.float64]) -> dict[str, float]:
    mm = e * 1e3
    return {
        "median": float(np.median(mm)),
        "rms": float(np.sqrt(np.mean(mm**2))),
        "p95": float(np.percentile(mm, 95)),
        "max": float(mm.max()),
    }


def compliance_arrays(result: CalibrationResult, data: Any, summary: dict[str, Any]) -> dict[str, NDArray[Any]]:
    """The deflection map (``compliance_position`` (K, 3), m; ``compliance_deflection`` (K,), m) and, for one
    block of points held out, ``heldout_rigid`` (n, 3), m; their statistics go into ``summary['compliance']``
    (mm). Empty without a compliance family."""
    cal = result.calibrated
    if "compliance" not in summary or not any(isinstance(f, Compliance) for f in cal.families):
        return {}
    rigid = _rigid(cal)
    q = candidate_poses(cal, DEFLECTION_SAMPLES, seed=result.seed)
    p = marker_points(cal, q)
    out = {"compliance_position": p, "compliance_deflection": np.linalg.norm(p - marker_points(rigid, q), axis=1)}
    summary["compliance"]["deflection_mm"] = {"samples": len(q), **_stats_mm(out["compliance_deflection"])}
    held = list(result.poses.held_out)
    after = result.heldout_errors[1]
    if getattr(type_of(data), "kind", None) == "point" and held and len(held) == len(after):  # tool points
        qh, mk = data.q[held], None if data.marker is None else data.marker[held]
        out["heldout_rigid"] = after - (marker_points(cal, qh, mk) - marker_points(rigid, qh, mk))
        summary["compliance"]["heldout_ignored_mm"] = _stats_mm(np.linalg.norm(out["heldout_rigid"], axis=1))
        summary["compliance"]["heldout_after_mm"] = _stats_mm(np.linalg.norm(after, axis=1))
    return out

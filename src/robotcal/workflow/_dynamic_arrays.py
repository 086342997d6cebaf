"""What a dynamic identification shows in its report: the held-out torques, measured and predicted.

When ``result.json`` has a ``dynamics`` entry (``robotcal dynamics``, :func:`robotcal.workflow.simulated_dynamics`)
and the data are joint torques, ``report_data.npz`` gets the held-out samples' times and torques,
measured and predicted by the calibrated robot (and by the physically consistent fit, when the entry
holds its parameters), for the report's torque plots and residual spectrum
(:mod:`robotcal.report._dynamics`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from robotcal.identification import type_of
from robotcal.kinematics import joint_torques
from robotcal.model import dynamic_names, inertial_parameters
from robotcal.workflow._result import CalibrationResult

DYNAMICS_ARRAYS = ("dynamics_time", "dynamics_measured", "dynamics_predicted", "dynamics_physical")
"""The arrays of ``report_data.npz`` a dynamic identification adds: times (N,), s; torques (N, n), N m."""


def dynamics_arrays(result: CalibrationResult, data: Any, summary: dict[str, Any]) -> dict[str, NDArray[Any]]:
    """The held-out samples' times, measured torques and predicted ones (see the module); empty when
    ``summary`` has no ``dynamics`` entry, the data are no :class:`~robotcal.measure.TorqueData` or
    nothing was held out."""
    dyn = summary.get("dynamics")
    held = list(result.poses.held_out)
    if not isinstance(dyn, dict) or getattr(type_of(data), "kind", None) != "torque" or not held:
        return {}
    h = data.subset(held)
    t = h.time if h.time is not None else np.arange(len(h), dtype=float)
    out = {
        "dynamics_time": np.asarray(t, dtype=float),
        "dynamics_measured": h.tau,
        "dynamics_predicted": joint_torques(result.calibrated, h.q, h.qd, h.qdd),
    }
    values = (dyn.get("physical") or {}).get("parameters")
    if isinstance(values, dict):
        model = result.calibrated
        pi = np.array([values[n] for n in dynamic_names(model)], dtype=float)
        out["dynamics_physical"] = joint_torques(model, h.q, h.qd, h.qdd, dynamic=pi)
        dyn["physical"]["base_values"] = base_values(result, values)
    return out


def base_values(result: CalibrationResult, values: dict[str, float]) -> dict[str, float]:
    """The base parameters of a full dynamic vector ``values`` (name to SI value): what each base parameter
    estimates, ``p_b + sum_j c_bj (p_j - nominal_j)`` (the identifiability report's combinations), so that
    another fit (the physically consistent one) is compared with the plain one base parameter by base parameter."""
    ident = result.result.identifiability
    if ident is None:
        return {}
    nominal = dict(zip(dynamic_names(result.model), inertial_parameters(result.model).tolist()))
    out = {}
    for b in ident.base:
        if b in values:
            combo = ident.combinations.get(b, {})
            out[b] = float(values[b] + sum(c * (values[j] - nominal[j]) for j, c in combo.items() if j in values))
    return out

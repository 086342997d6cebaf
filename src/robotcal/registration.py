r"""Where is the measuring device? Closed-form estimates of the base frame and the tool point.

A laser tracker or motion-capture system measures in its own frame, and the marker sits at
an unknown point on the flange. Before the iterative fit, both are estimated from the
nominal kinematics: with flange frames :math:`(R_k, p_k)` of the model and measured points
:math:`y_k`, minimise :math:`\sum_k \|R_B (p_k + R_k t) + t_B - y_k\|^2` over the device frame
:math:`(R_B, t_B)` and the tool point :math:`t` by alternating two exact steps: for a given
:math:`t`, the rotation and translation of the point sets (Kabsch's SVD solution, a proper
rotation whatever the device's orientation); for a given :math:`R_B`, the linear least-squares
solution for :math:`t` and :math:`t_B`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robotcal.errors import DataError
from robotcal.kinematics import forward_kinematics
from robotcal.measurements import Measurements
from robotcal.robot import RobotModel
from robotcal.transforms import matrix_to_rpy


def kabsch(x: NDArray[np.float64], y: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Rotation R (3, 3) and translation t (3,) minimising sum |R x_k + t - y_k|^2 (x, y: (N, 3))."""
    cx, cy = x.mean(axis=0), y.mean(axis=0)
    H = (x - cx).T @ (y - cy)
    U, _, Vt = np.linalg.svd(H)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    R = Vt.T @ D @ U.T
    return R, cy - R @ cx


@dataclass(frozen=True)
class Registration:
    """Estimated device frame and tool point.

    Attributes
    ----------
    base : ndarray, shape (4, 4)
        Transform from the model's world frame to the device frame.
    tool_point : ndarray, shape (3,)
        Measured point in the nominal tool frame, m.
    rms : float
        RMS distance of the measured points to the registered nominal model, m.
    iterations : int
    """

    base: NDArray[np.float64]
    tool_point: NDArray[np.float64]
    rms: float
    iterations: int

    def apply(self, model: RobotModel) -> RobotModel:
        """``model`` seen from the device: base in the device frame, tool at the measured point."""
        tool = np.array(model.tool)
        tool[:3, 3] = tool[:3, 3] + tool[:3, :3] @ self.tool_point
        return replace(model, base=self.base @ model.base, tool=tool)

    def to_dict(self) -> dict[str, Any]:
        return {"base_xyz_m": self.base[:3, 3].tolist(), "base_rpy_deg": np.degrees(matrix_to_rpy(self.base[:3, :3])).tolist(),
                "tool_point_m": self.tool_point.tolist(), "rms_mm": self.rms * 1e3, "iterations": self.iterations}


def register(model: RobotModel, data: Measurements, *, tool_point: bool = True, max_iterations: int = 100,
             tol: float = 1e-12) -> Registration:
    """Estimate the device frame (and the tool point) from nominal kinematics and measured points.

    Parameters
    ----------
    model : RobotModel
        Nominal model; its base and tool transforms are the starting frames.
    data : Measurements
        At least 3 poses whose points are not collinear (4 with ``tool_point``).
    tool_point : bool
        Also estimate the measured point on the flange.
    max_iterations : int
    tol : float
        Stop when the estimate moves less than this, m.

    Raises
    ------
    DataError
        Too few poses, or points that do not span a plane.
    """
    need = 4 if tool_point else 3
    if len(data) < need:
        raise DataError(f"registering the device frame needs at least {need} poses, got {len(data)}")
    T = forward_kinematics(model, data.q)
    Rk, pk, y = T[:, :3, :3], T[:, :3, 3], data.position
    spread = np.linalg.svd(y - y.mean(axis=0), compute_uv=False)
    if spread[1] < 1e-6 * max(spread[0], 1e-12):
        raise DataError("the measured points are (nearly) collinear: the device frame cannot be registered")
    t = np.zeros(3)
    R = np.eye(3)
    tb = np.zeros(3)
    for it in range(1, max_iterations + 1):
        R, tb = kabsch(pk + np.einsum("nij,j->ni", Rk, t), y)
        if not tool_point:
            break
        # y_k - R p_k = (R R_k) t + t_B: linear in (t, t_B)
        A = np.concatenate([np.einsum("ij,njk->nik", R, Rk), np.broadcast_to(np.eye(3), (len(y), 3, 3))], axis=2).reshape(-1, 6)
        b = (y - pk @ R.T).ravel()
        sol, *_ = np.linalg.lstsq(A, b, rcond=None)
        t_new = sol[:3]
        moved = float(np.linalg.norm(t_new - t))
        t = t_new
        if moved < tol:
            break
    R, tb = kabsch(pk + np.einsum("nij,j->ni", Rk, t), y)
    B = np.eye(4)
    B[:3, :3], B[:3, 3] = R, tb
    pred = (pk + np.einsum("nij,j->ni", Rk, t)) @ R.T + tb
    rms = float(np.sqrt(np.mean(np.sum((pred - y) ** 2, axis=1))))
    return Registration(B, t, rms, it)

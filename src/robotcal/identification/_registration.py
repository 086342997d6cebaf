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

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robotcal.core import DataError, matrix_to_rpy
from robotcal.kinematics import forward_kinematics
from robotcal.measure import Measurements
from robotcal.model import RobotModel


def kabsch(x: NDArray[np.float64], y: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Rotation R (3, 3) and translation t (3,) minimising sum |R x_k + t - y_k|^2 (x, y: (N, 3))."""
    cx, cy = x.mean(axis=0), y.mean(axis=0)
    H = (x - cx).T @ (y - cy)
    U, _, Vt = np.linalg.svd(H)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    R = Vt.T @ D @ U.T
    return R, cy - R @ cx


@dataclass(frozen=True, kw_only=True)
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
    markers: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 3)))
    """Further markers in the (registered) tool frame, shape (M - 1, 3), m."""

    def apply(self, model: RobotModel) -> RobotModel:
        """``model`` seen from the device: base in the device frame, tool at the measured point."""
        tool = np.array(model.tool)
        tool[:3, 3] = tool[:3, 3] + tool[:3, :3] @ self.tool_point
        markers = tuple(tuple(m) for m in self.markers) if len(self.markers) else model.markers
        return replace(model, base=self.base @ model.base, tool=tool, markers=markers)

    def to_dict(self) -> dict[str, Any]:
        return {
            "base_xyz_m": self.base[:3, 3].tolist(),
            "base_rpy_deg": np.degrees(matrix_to_rpy(self.base[:3, :3])).tolist(),
            "tool_point_m": self.tool_point.tolist(),
            "markers_m": self.markers.tolist(),
            "rms_mm": self.rms * 1e3,
            "iterations": self.iterations,
        }


def register(
    model: RobotModel, data: Measurements, *, tool_point: bool = True, max_iterations: int = 100, tol: float = 1e-12
) -> Registration:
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
    mk = np.zeros(len(y), dtype=int) if data.marker is None else np.asarray(data.marker)
    M = max(int(mk.max()) + 1, model.n_markers)
    t: NDArray[Any] = np.zeros((M, 3))  # every marker's point in the tool frame; marker 0 starts at the tool origin
    for m in range(1, model.n_markers):
        t[m] = model.markers[m - 1]
    point = lambda: pk + np.einsum("nij,nj->ni", Rk, t[mk])  # noqa: E731
    N = len(y)
    for it in range(1, max_iterations + 1):  # noqa: B007 (the count is reported after the loop)
        R, tb = kabsch(point(), y)
        if not tool_point:
            break
        # y_k - R p_k = (R R_k) t_{m(k)} + t_B: linear in the point of every marker seen, and t_B
        seen = np.unique(mk)  # a marker no row measured keeps its nominal point
        A = np.zeros((N, 3, 3 * len(seen) + 3))
        RRk = np.einsum("ij,njk->nik", R, Rk)
        for c, m in enumerate(seen):
            A[mk == m, :, 3 * c : 3 * c + 3] = RRk[mk == m]
        A[:, :, -3:] = np.eye(3)
        sol, *_ = np.linalg.lstsq(A.reshape(N * 3, -1), (y - pk @ R.T).ravel(), rcond=None)
        t_new = t.copy()
        t_new[seen] = sol[:-3].reshape(len(seen), 3)
        moved = float(np.abs(t_new - t).max())
        t = t_new
        if moved < tol:
            break
    R, tb = kabsch(point(), y)
    B = np.eye(4)
    B[:3, :3], B[:3, 3] = R, tb
    rms = float(np.sqrt(np.mean(np.sum((point() @ R.T + tb - y) ** 2, axis=1))))
    return Registration(base=B, tool_point=t[0].copy(), rms=rms, iterations=it, markers=t[1:] - t[0])

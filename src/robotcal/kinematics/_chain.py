r"""Batched forward kinematics and analytic Jacobians of a serial chain.

A chain is compiled into a list of *elementary motions*, each a rotation about or a translation
along one axis of the current frame, whose value is a kinematic parameter (plus the joint value
for the joint's own motion). One joint row is

* modified DH (Craig, the paper's Eq. 4):
  :math:`{}^{i-1}T_i = R_x(\alpha_{i-1})\,T_x(a_{i-1})\,R_z(\theta_i)\,T_z(d_i)`;
* standard DH: :math:`{}^{i-1}T_i = R_z(\theta_i)\,T_z(d_i)\,T_x(a_i)\,R_x(\alpha_i)`;
* a Hayati row (parallel axes) adds :math:`R_y(\beta)` after the x motions (see :mod:`robotcal.model._robot`);

and the chain is ``base @ base-correction @ rows... @ tool @ tool-correction``.

Because every motion acts along a unit axis ``u`` through a point ``o`` (both in world
coordinates), the derivative of the end-effector pose with respect to that motion's value is
exact and cheap: a rotation gives :math:`\partial p/\partial\phi = u \times (p - o)` and angular
rate ``u``; a translation gives :math:`\partial p/\partial\phi = u` and no rotation. Summing those
columns per parameter gives the parameter Jacobian; per joint, the joint Jacobian.

All functions take joint arrays ``q`` of shape (N, n) (rad for revolute, m for prismatic joints)
and loop over the chain's motions, never over poses. The n columns are the independent joints
(``model.joint_names``): a mimic follower's value is expanded inside, ``multiplier * q_leader``
(:func:`joint_values`), so its motion column counts in its leader's joint Jacobian column
(times the multiplier) and, times ``q_leader``, in the column of its ``mimic{i}`` parameter. A 1-D ``q`` of shape (n,) is one pose and
returns results without the leading N axis.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robotcal.core._errors import DataError, ParameterError
from robotcal.core._transforms import align_z, axis_angle_matrix, rot_x, rot_y, rot_z
from robotcal.model._robot import Joint, RobotModel

ROT_X, ROT_Y, ROT_Z, TRANS_X, TRANS_Y, TRANS_Z, FIXED = range(7)
# Columns mixed by a rotation about x, y, z: R @ Rot_k(c, s) updates (a, b) to (c a + s b, c b - s a).
_PAIRS = ((1, 2), (2, 0), (0, 1))


@dataclass(frozen=True)
class _Motion:
    kind: int
    param: int = -1  # index in the parameter vector, -1 for a fixed transform
    joint: int = -1  # joint whose value adds to the parameter, -1 for none
    fixed: NDArray[np.float64] | None = None


@dataclass(frozen=True)
class _Chain:
    motions: tuple[_Motion, ...]
    link_ends: tuple[int, ...]  # index of the motion completing link frame i, shape (rows,)
    n_params: int
    n_joints: int  # independent joints: the columns of q
    source: NDArray[np.int64]  # per row: the column of q it takes its value from, shape (rows,)
    mimic_param: NDArray[np.int64]  # per row: index of its mimic multiplier, or -1, shape (rows,)

    @property
    def has_mimic(self) -> bool:
        """True when some row follows another joint (else q's columns are the rows' values)."""
        return bool(np.any(self.mimic_param >= 0))


STACK_POSES = 256
"""Up to this many poses the Jacobian's cross products are computed in one call."""


def _frame_motions(first: int) -> list[_Motion]:
    """Correction of a base or tool frame: Trans(x, y, z) Rz(rz) Ry(ry) Rx(rx)."""
    return [
        _Motion(TRANS_X, first + 0),
        _Motion(TRANS_Y, first + 1),
        _Motion(TRANS_Z, first + 2),
        _Motion(ROT_Z, first + 5),
        _Motion(ROT_Y, first + 4),
        _Motion(ROT_X, first + 3),
    ]


@lru_cache(maxsize=128)
def _compile(model: RobotModel) -> _Chain:
    n = model.n_joints
    motions: list[_Motion] = [_Motion(FIXED, fixed=np.array(model.base))]
    motions += _frame_motions(model.parameter_index("base_x"))
    link_ends = []
    for i, j in enumerate(model.joints):
        k = {f: model.parameter_index(f"{f}{i + 1}") for f in j.fields}
        jr = i if j.revolute else -1
        jp = -1 if j.revolute else i
        beta = [_Motion(ROT_Y, k["beta"])] if "beta" in k else []
        if j.convention == "urdf":
            # origin, its corrections, then the joint motion about/along the axis through axis_point
            Ra = align_z(j.axis)
            p = np.array(j.axis_point)
            pre, post = np.eye(4), np.eye(4)
            pre[:3, :3], pre[:3, 3] = Ra, p
            post[:3, :3], post[:3, 3] = Ra.T, -Ra.T @ p
            off = k[j.offset_field]
            row = [_Motion(FIXED, fixed=j.origin_matrix)]
            row += [_Motion(kind, k[f]) for kind, f in zip((TRANS_X, TRANS_Y, TRANS_Z), ("x", "y", "z"))]
            row += [_Motion(ROT_Z, k["rz"]), _Motion(ROT_Y, k["ry"]), _Motion(ROT_X, k["rx"])]
            row += [
                _Motion(FIXED, fixed=pre),
                _Motion(ROT_Z if j.revolute else TRANS_Z, off, i),
                _Motion(FIXED, fixed=post),
            ]
        elif j.convention == "mdh":
            row = [
                _Motion(ROT_X, k["alpha"]),
                _Motion(TRANS_X, k["a"]),
                *beta,
                _Motion(ROT_Z, k["theta"], jr),
                _Motion(TRANS_Z, k["d"], jp),
            ]
        else:
            row = [
                _Motion(ROT_Z, k["theta"], jr),
                _Motion(TRANS_Z, k["d"], jp),
                _Motion(TRANS_X, k["a"]),
                _Motion(ROT_X, k["alpha"]),
                *beta,
            ]
        motions += row
        link_ends.append(len(motions) - 1)
    motions.append(_Motion(FIXED, fixed=np.array(model.tool)))
    motions += _frame_motions(model.parameter_index("tool_x"))
    src = np.array([c for c, _ in model.mimic_map], dtype=np.int64)
    mp = np.array([k for _, k in model.mimic_map], dtype=np.int64)
    return _Chain(tuple(motions), tuple(link_ends), len(model.parameter_names), n, src, mp)


def _row_gains(chain: _Chain, params: NDArray[np.float64]) -> NDArray[np.float64]:
    """Per row: 1, or the mimic multiplier of a follower, shape (rows,)."""
    return np.where(chain.mimic_param >= 0, params[np.maximum(chain.mimic_param, 0)], 1.0)


def joint_values(model: RobotModel, q: ArrayLike, params: ArrayLike | None = None) -> NDArray[np.float64]:
    """The value of every joint of the chain, mimic followers included.

    Parameters
    ----------
    model : RobotModel
    q : array_like, shape (N, n) or (n,)
        Independent joint values (``model.joint_names``), rad or m.
    params : array_like, shape (P,), optional
        Parameter vector (its ``mimic{i}`` multipliers are used); default nominal.

    Returns
    -------
    ndarray, shape (N, len(model.joints)) or (len(model.joints),)
        Row i is ``q[leader] * mimic{i}`` for a follower (its offset is the row's ``theta{i}``
        or ``d{i}``, applied by the kinematics) and its own column otherwise.
    """
    qa, single = _check_q(model, q)
    chain = _compile(model)
    full = qa[:, chain.source] * _row_gains(chain, _check_params(model, params))
    return full[0] if single else full


def row_at_zero(j: Joint) -> NDArray[np.float64]:
    """Transform (4, 4) of one joint row at joint value 0 (offsets included), in the parent frame."""
    T = np.eye(4)
    if j.convention == "urdf":  # origin, then the joint offset about/along the axis through axis_point
        p = np.array(j.axis_point)
        M = np.eye(4)
        if j.revolute:
            M[:3, :3] = axis_angle_matrix(j.axis, j.theta)
            M[:3, 3] = p - M[:3, :3] @ p
        else:
            M[:3, 3] = np.array(j.axis) * j.d
        return j.origin_matrix @ M
    Ry = rot_y(j.beta) if j.beta is not None else np.eye(3)
    if j.convention == "mdh":
        R = rot_x(j.alpha) @ Ry @ rot_z(j.theta)
        p = np.array([j.a, 0.0, 0.0]) + rot_x(j.alpha) @ Ry @ np.array([0.0, 0.0, j.d])
    else:
        R = rot_z(j.theta) @ rot_x(j.alpha) @ Ry
        p = rot_z(j.theta) @ np.array([j.a, 0.0, j.d])
    T[:3, :3], T[:3, 3] = R, p
    return T


def _check_q(model: RobotModel, q: ArrayLike) -> tuple[NDArray[np.float64], bool]:
    arr = np.asarray(q, dtype=float)
    single = arr.ndim == 1
    if single:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != model.n_joints:
        raise DataError(f"joint array has shape {np.shape(q)}, expected (N, {model.n_joints}) for model {model.name!r}")
    if not np.all(np.isfinite(arr)):
        rows = np.flatnonzero(~np.all(np.isfinite(arr), axis=1))
        raise DataError(f"joint array has non-finite values in row(s) {rows[:10].tolist()}")
    return arr, single


def _check_params(model: RobotModel, params: ArrayLike | None) -> NDArray[np.float64]:
    if params is None:
        return model.parameters
    vec = np.asarray(params, dtype=float)
    P = len(model.parameter_names)
    if vec.shape != (P,):
        raise ParameterError(f"parameter vector has shape {vec.shape}, expected ({P},) for model {model.name!r}")
    if not np.all(np.isfinite(vec)):
        bad = [model.parameter_names[i] for i in np.flatnonzero(~np.isfinite(vec))]
        raise ParameterError(f"non-finite parameter values: {', '.join(bad)}")
    return vec


def _evaluate(
    model: RobotModel,
    q: NDArray[np.float64],
    params: NDArray[np.float64],
    *,
    param_jac: bool = False,
    joint_jac: bool = False,
    links: bool = False,
) -> tuple[NDArray[np.float64], NDArray | None, NDArray | None, NDArray | None]:
    chain = _compile(model)
    q_ind = q
    gains = _row_gains(chain, params)
    if chain.has_mimic:
        q = q_ind[:, chain.source] * gains  # one column per row of the chain
    N = q.shape[0]
    R = np.broadcast_to(np.eye(3), (N, 3, 3)).copy()
    p = np.zeros((N, 3))
    need_axes = param_jac or joint_jac
    axes: list[tuple[_Motion, NDArray, NDArray]] = []
    link_R, link_p = [], []
    link_set = set(chain.link_ends)
    for idx, m in enumerate(chain.motions):
        if m.kind == FIXED:
            assert m.fixed is not None  # a FIXED motion carries its transform
            p = p + R @ m.fixed[:3, 3]
            R = R @ m.fixed[:3, :3]
        else:
            v = params[m.param] + q[:, m.joint] if m.joint >= 0 else params[m.param]
            k = m.kind % 3
            if m.kind < TRANS_X:
                if m.joint >= 0 or v != 0.0:
                    a, b = _PAIRS[k]
                    c, s = np.cos(v), np.sin(v)
                    if m.joint >= 0:
                        c, s = c[:, None], s[:, None]
                    Ra, Rb = R[:, :, a].copy(), R[:, :, b]
                    R[:, :, a] = c * Ra + s * Rb
                    R[:, :, b] = c * Rb - s * Ra
            elif m.joint >= 0:
                p = p + R[:, :, k] * v[:, None]
            elif v != 0.0:
                p = p + R[:, :, k] * v
            if need_axes:
                axes.append((m, R[:, :, k].copy(), p.copy()))
        if links and idx in link_set:
            link_R.append(R.copy())
            link_p.append(p.copy())

    T = np.zeros((N, 4, 4))
    T[:, :3, :3] = R
    T[:, :3, 3] = p
    T[:, 3, 3] = 1.0

    Jp = np.zeros((N, 6, chain.n_params)) if param_jac else None
    Jq = np.zeros((N, 6, chain.n_joints)) if joint_jac else None
    # Every rotation's column is u x (p - o). For few poses, one cross product over all of them,
    # shape (M, N, 3), saves the per-call overhead; for many, stacking would cost more than it saves.
    rot = [a for a in axes if a[0].kind < TRANS_X]
    stacked = (
        iter(np.cross(np.stack([u for _, u, _ in rot]), p[None] - np.stack([o for _, _, o in rot])))
        if rot and N <= STACK_POSES
        else None
    )
    for m, u, o in axes:
        if m.kind < TRANS_X:
            col_p, col_w = (next(stacked) if stacked is not None else np.cross(u, p - o)), u
        else:
            col_p, col_w = u, None
        cols: list[tuple[NDArray | None, int, NDArray | None]] = [(Jp, m.param, None)]
        if m.joint >= 0:  # the joint's own motion: its column of q, scaled by a mimic multiplier
            cols.append((Jq, int(chain.source[m.joint]), gains[m.joint] if chain.mimic_param[m.joint] >= 0 else None))
            if chain.mimic_param[m.joint] >= 0:  # d value / d multiplier = q_leader
                cols.append((Jp, int(chain.mimic_param[m.joint]), q_ind[:, chain.source[m.joint], None]))
        for J, i, g in cols:
            if J is None or i < 0:
                continue
            J[:, :3, i] += col_p if g is None else g * col_p
            if col_w is not None:
                J[:, 3:, i] += col_w if g is None else g * col_w

    L = None
    if links:
        L = np.zeros((N, len(chain.link_ends), 4, 4))
        L[:, :, :3, :3] = np.stack(link_R, axis=1)
        L[:, :, :3, 3] = np.stack(link_p, axis=1)
        L[:, :, 3, 3] = 1.0
    return T, Jp, Jq, L


def forward_kinematics(model: RobotModel, q: ArrayLike, params: ArrayLike | None = None) -> NDArray[np.float64]:
    """Tool (end-effector) frames in the world frame.

    Parameters
    ----------
    model : RobotModel
        The chain.
    q : array_like, shape (N, n) or (n,)
        Joint values, rad (revolute) or m (prismatic).
    params : array_like, shape (P,), optional
        Full kinematic parameter vector (see :mod:`robotcal.model._robot`); default the model's nominal.

    Returns
    -------
    ndarray, shape (N, 4, 4) or (4, 4)
        Homogeneous transforms; translations in m.
    """
    qa, single = _check_q(model, q)
    T = _evaluate(model, qa, _check_params(model, params))[0]
    return T[0] if single else T


def link_frames(model: RobotModel, q: ArrayLike, params: ArrayLike | None = None) -> NDArray[np.float64]:
    """World frames of every link (DH frame i after joint i, mimic followers included).

    Returns
    -------
    ndarray, shape (N, len(model.joints), 4, 4) or (len(model.joints), 4, 4)
    """
    qa, single = _check_q(model, q)
    L = _evaluate(model, qa, _check_params(model, params), links=True)[3]
    assert L is not None
    return L[0] if single else L


def parameter_jacobian(
    model: RobotModel, q: ArrayLike, params: ArrayLike | None = None
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Tool frames and the Jacobian of the tool pose with respect to every kinematic parameter.

    Parameters
    ----------
    model : RobotModel
    q : array_like, shape (N, n) or (n,)
        Joint values, rad or m.
    params : array_like, shape (P,), optional
        Parameter vector at which to linearise; default nominal.

    Returns
    -------
    T : ndarray, shape (N, 4, 4)
        Tool frames.
    J : ndarray, shape (N, 6, P)
        Rows 0-2: derivative of the tool position (m per m, or m per rad); rows 3-5: angular
        rate of the tool frame in world coordinates (rad per unit), so that
        ``dR = skew(J[:, 3:] @ dphi) @ R``. Columns follow ``model.parameter_names``.
    """
    qa, single = _check_q(model, q)
    T, J, _, _ = _evaluate(model, qa, _check_params(model, params), param_jac=True)
    assert J is not None
    return (T[0], J[0]) if single else (T, J)


def joint_jacobian(
    model: RobotModel, q: ArrayLike, params: ArrayLike | None = None
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Tool frames and the geometric Jacobian with respect to the joint values.

    Returns
    -------
    T : ndarray, shape (N, 4, 4)
    J : ndarray, shape (N, 6, n)
        Linear (rows 0-2, m per rad or m per m) and angular (rows 3-5, world frame) parts.
    """
    qa, single = _check_q(model, q)
    T, _, J, _ = _evaluate(model, qa, _check_params(model, params), joint_jac=True)
    assert J is not None
    return (T[0], J[0]) if single else (T, J)


def _marker_offsets(model: RobotModel, phi: NDArray[np.float64]) -> NDArray[np.float64]:
    """Every marker's point in the tool frame, with its corrections, shape (M, 3); marker 0 at the origin."""
    t = model.parameter_index("tool_x")
    offsets = np.zeros((model.n_markers, 3))
    for m in range(1, model.n_markers):
        offsets[m] = np.array(model.markers[m - 1]) + phi[t + 6 + 3 * (m - 1) : t + 9 + 3 * (m - 1)]
    return offsets


def marker_jacobian(
    model: RobotModel, q: ArrayLike, marker: ArrayLike, params: ArrayLike | None = None
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Positions of the measured markers and their Jacobian with respect to every parameter.

    Parameters
    ----------
    model : RobotModel
    q : array_like, shape (N, n)
    marker : array_like of int, shape (N,)
        Which marker each row measures: 0 is the tool frame's origin, k >= 1 the model's
        ``markers[k - 1]``.
    params : array_like, shape (P,), optional

    Returns
    -------
    points : ndarray, shape (N, 3)
        Marker positions, m.
    J : ndarray, shape (N, 3, P)
        ``d point / d parameter``: the tool's position Jacobian moved to the marker,
        ``J_p - skew(R o) J_w``, plus ``R`` in the columns of the row's own marker offset.
    """
    qa, _ = _check_q(model, q)
    phi = _check_params(model, params)
    k = np.asarray(marker, dtype=int)
    if k.shape != (qa.shape[0],) or (k.size and (k.min() < 0 or k.max() >= model.n_markers)):
        raise DataError(f"marker indices must be 0..{model.n_markers - 1}, one per pose")
    T, J = _evaluate(model, qa, phi, param_jac=True)[:2]
    assert J is not None
    R, p = T[:, :3, :3], T[:, :3, 3]
    t = model.parameter_index("tool_x")
    lever = np.einsum("nij,nj->ni", R, _marker_offsets(model, phi)[k])  # R o, world frame
    points = p + lever
    Jm = J[:, :3] - np.cross(lever[:, :, None], J[:, 3:], axis=1)  # J_p + w x (R o) = J_p - (R o) x w
    for m in range(1, model.n_markers):
        rows = k == m
        c = t + 6 + 3 * (m - 1)
        Jm[rows, :, c : c + 3] = R[rows]
    return points, Jm


def marker_points(
    model: RobotModel, q: ArrayLike, marker: ArrayLike | None = None, params: ArrayLike | None = None
) -> NDArray[np.float64]:
    """Positions (N, 3), m, of the marker each row measures (``marker`` None: the tool origin)."""
    T = forward_kinematics(model, q, params)
    T = T[None] if T.ndim == 2 else T
    if marker is None:
        return T[:, :3, 3]
    offsets = _marker_offsets(model, _check_params(model, params))
    k = np.asarray(marker, dtype=int)
    return T[:, :3, 3] + np.einsum("nij,nj->ni", T[:, :3, :3], offsets[k])

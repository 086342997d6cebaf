r"""The joint-torque regressor :math:`Y(q, \dot q, \ddot q)`: rigid-body inverse dynamics, linear in the dynamic parameters.

The torques a serial arm's drives exert are :math:`\tau = Y(q, \dot q, \ddot q)\, \pi`, with
:math:`\pi` the links' standard inertial parameters and the joints' friction
(:mod:`robotcal.model._dynamic`: 10 per link about its link frame, 4 per joint). The regressor is a
recursive Newton-Euler pass written for every sample at once (arrays of shape (N, ...); the loops
run over the chain's rows, never over samples):

* **forward**, base to tip, in the world frame: each row's joint line (unit axis :math:`u_r`
  through :math:`o_r`, from the chain's own walk, :func:`~robotcal.kinematics.link_frames`) gives
  its spatial axis :math:`S_r = (u_r, o_r \times u_r)` (revolute) or :math:`(0, u_r)` (prismatic),
  and the links' spatial velocities and accelerations (about the world origin) follow as
  :math:`V_r = V_{r-1} + S_r \dot v_r`, :math:`A_r = A_{r-1} + S_r \ddot v_r + (V_r \times S_r)
  \dot v_r`, from :math:`A_0 = (0, -g)` (gravity as an upward acceleration of the base);
* **per link** k, in its link frame: with angular velocity :math:`\omega`, angular acceleration
  :math:`\alpha` and the classical acceleration :math:`a` of the frame's origin, the link's force
  and moment about its origin are linear in its parameters :math:`(m, h = m c, I_O)`:
  :math:`f = m a + (\alpha^\times + \omega^\times \omega^\times) h`,
  :math:`n = I_O \alpha + \omega \times I_O \omega + h \times a`;
* **projection**: row :math:`r \le k` carries link k's wrench, so its torque is
  :math:`u_r \cdot (n + (p_k - o_r) \times f)` (revolute) or :math:`u_r \cdot f` (prismatic), all
  rotated into link k's frame once.

The rows' values come from the readings as in :func:`~robotcal.kinematics.gravity_torques`: row
r's value is ``(1 + gain_c) * multiplier_r * q_c`` (plus offsets), its rates are that factor times
the readings' rates (exact for the gains and mimic multipliers; a plug-in joint family whose rate
varies with the reading misses its curvature term), and a row's torque adds to its column times
the same factor. Friction acts on each row's own motion: ``fv qd + fc sign(qd) + fo + Ia qdd``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robotcal.core import DataError
from robotcal.kinematics._chain import Chain, _chain_of, _check_params, _check_q, _walk
from robotcal.kinematics._statics import STANDARD_GRAVITY, _check_gravity, _columns
from robotcal.model import TRANS_X, RobotModel, dynamic_names, inertial_parameters

_Array = NDArray[np.float64]
# Vectors here are component-first, shape (3, ...): the components are contiguous and the arithmetic
# below is elementwise over samples (numpy's cross and small batched matmuls cost several times more).


def _cross(a: _Array, b: _Array) -> _Array:
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _dot(a: _Array, b: _Array) -> _Array:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _sym(x: _Array, w: _Array) -> list[_Array]:
    """``x^T L(w)``, where ``I @ w == L(w) @ (Ixx, Ixy, Ixz, Iyy, Iyz, Izz)``: 6 arrays."""
    return [
        x[0] * w[0],
        x[0] * w[1] + x[1] * w[0],
        x[0] * w[2] + x[2] * w[0],
        x[1] * w[1],
        x[1] * w[2] + x[2] * w[1],
        x[2] * w[2],
    ]


@dataclass(frozen=True)
class _Motion:
    """One row's link, world frame, about the world origin: angular velocity w, velocity v of the point at the
    origin, angular acceleration al and spatial acceleration a, each (3, N)."""

    w: _Array
    v: _Array
    al: _Array
    a: _Array


def _forward(u: _Array, o: _Array, revolute: NDArray[np.bool_], qd: _Array, qdd: _Array, g: _Array) -> list[_Motion]:
    """The spatial velocity and acceleration of every row's link (rows' axes u, points o (3, rows, N); rates (rows, N))."""
    N = u.shape[2]
    w, v, al = np.zeros((3, N)), np.zeros((3, N)), np.zeros((3, N))
    a = np.repeat(-g[:, None], N, axis=1)
    out = []
    for r in range(u.shape[1]):
        ur, dq, ddq = u[:, r], qd[r], qdd[r]
        if revolute[r]:
            sv = _cross(o[:, r], ur)
            w, v = w + ur * dq, v + sv * dq
            al = al + ur * ddq + _cross(w, ur) * dq
            a = a + sv * ddq + (_cross(w, sv) + _cross(v, ur)) * dq
        else:
            v = v + ur * dq
            a = a + ur * ddq + _cross(w, ur) * dq
        out.append(_Motion(w, v, al, a))
    return out


def _to_link(R: _Array, x: _Array) -> _Array:
    """World vectors x (3, ...) in the link frame ``R`` (3, 3, N): ``R^T x``."""
    return np.array([R[0, j] * x[0] + R[1, j] * x[1] + R[2, j] * x[2] for j in range(3)])


def _link_torques(m: _Motion, R: _Array, p: _Array, u: _Array, o: _Array, revolute: NDArray[np.bool_]) -> list[_Array]:
    """The torque of rows 0..k-1 (axes u, points o (3, k, N)) per unit of each parameter of the link
    (R (3, 3, N), p (3, N)) moving with ``m``: 10 arrays (k, N).

    The link's force and moment are ``f = m acc + (al^x + w^x w^x) h`` and ``n = I al + w x I w + h x acc``
    (link frame, about its origin); row r's torque is ``s_f . f + s_n . n`` with ``s_f = u x (p - o)``,
    ``s_n = u`` (revolute) or ``s_f = u``, ``s_n = 0`` (prismatic), in the link frame.
    """
    acc = m.a + _cross(m.al, p) + _cross(m.w, m.v + _cross(m.w, p))  # classical acceleration of p
    w, al, acc = (_to_link(R, x)[:, None] for x in (m.w, m.al, acc))
    sn = _to_link(R, u)
    sf = _to_link(R, _cross(u, p[:, None] - o))
    if not revolute.all():
        rev = revolute[None, :, None]
        sf, sn = np.where(rev, sf, sn), np.where(rev, sn, 0.0)
    h = _cross(sf, al) + _cross(w, _cross(w, sf)) + _cross(acc, sn)
    inertia = [x + y for x, y in zip(_sym(sn, al), _sym(_cross(sn, w), w))]
    return [_dot(sf, acc), h[0], h[1], h[2], *inertia]


def _coulomb(qd: _Array, deadband: float) -> _Array:
    return np.where(np.abs(qd) > deadband, np.sign(qd), 0.0)


def _check_rates(chain: Chain, q: _Array, qd: ArrayLike, qdd: ArrayLike) -> tuple[_Array, _Array]:
    out = []
    for name, x in (("qd", qd), ("qdd", qdd)):
        arr = np.asarray(x, dtype=float)
        arr = arr[None, :] if arr.ndim == 1 else arr
        if arr.shape != q.shape:
            raise DataError(f"{name}= has shape {np.shape(x)}, expected {q.shape} like q (model {chain.name!r})")
        if not np.all(np.isfinite(arr)):
            raise DataError(
                f"{name}= has non-finite values in row(s) {np.flatnonzero(~np.isfinite(arr).all(1))[:10].tolist()}"
            )
        out.append(arr)
    return out[0], out[1]


def _fill(
    chain: Chain, qa: _Array, va: _Array, aa: _Array, phi: _Array, g: _Array, friction: bool, deadband: float
) -> _Array:
    """The regressor's (n, K, N) array of readings, rates and accelerations (N, n) each, checked."""
    q_rows, D = _columns(chain, qa, phi)
    src = np.asarray(chain.source)
    fac = D[:, np.arange(len(src)), src].T  # (rows, N): d value_r / d q_source(r), the only non-zero of D's row
    v_rows, a_rows = fac * va[:, src].T, fac * aa[:, src].T
    _, _, axes, link_R, link_p = _walk(chain, q_rows, phi, True, True)
    joint_axes = [x for x in axes if x[0].joint >= 0]  # one per row, in row order
    revolute = np.array([x[0].kind < TRANS_X for x in joint_axes])
    u = np.ascontiguousarray(np.stack([x[1] for x in joint_axes]).transpose(2, 0, 1))  # (3, rows, N)
    o = np.ascontiguousarray(np.stack([x[2] for x in joint_axes]).transpose(2, 0, 1))
    motions = _forward(u, o, revolute, v_rows, a_rows, g)
    N, rows, n = qa.shape[0], len(joint_axes), chain.n_joints
    Yt = np.zeros((n, rows * (14 if friction else 10), N))
    unit = bool(np.all(fac == 1.0))
    for k in range(rows):
        R, p = np.ascontiguousarray(link_R[k].transpose(1, 2, 0)), np.ascontiguousarray(link_p[k].T)
        cols = _link_torques(motions[k], R, p, u[:, : k + 1], o[:, : k + 1], revolute[: k + 1])
        for r in range(k + 1):
            for j, c in enumerate(cols):
                Yt[src[r], 10 * k + j] += c[r] if unit else fac[r] * c[r]
    if friction:
        for r in range(rows):
            F = (v_rows[r], _coulomb(v_rows[r], deadband), np.ones(N), a_rows[r])
            for j, c in enumerate(F):
                Yt[src[r], 10 * rows + 4 * r + j] += fac[r] * c
    return Yt


def torque_regressor(
    model: RobotModel | Chain,
    q: ArrayLike,
    qd: ArrayLike,
    qdd: ArrayLike,
    params: ArrayLike | None = None,
    *,
    gravity: ArrayLike = STANDARD_GRAVITY,
    friction: bool = True,
    deadband: float = 0.0,
) -> NDArray[np.float64]:
    r"""The joint-torque regressor :math:`Y`: ``tau = Y @ pi`` for the dynamic parameters ``pi``.

    Parameters
    ----------
    model : RobotModel or Chain
        The robot (its geometry; the inertials are not read).
    q, qd, qdd : array_like, shape (N, n) or (n,)
        Independent joints' readings, their velocities and accelerations (rad, rad/s, rad/s^2; m,
        m/s, m/s^2 for prismatic joints).
    params : array_like, shape (P,), optional
        The chain's parameter vector (geometry, gains, mimic multipliers); default nominal.
    gravity : array_like, shape (3,)
        Gravitational acceleration in the chain's world frame, m/s^2; default ``(0, 0, -9.81)``.
    friction : bool
        Append each joint's 4 friction columns (viscous, Coulomb, offset, armature), then the columns
        of the families acting on the torques (:attr:`~robotcal.model.Family.torques`: a coupled
        motor's ``Iam, fvm, fcm``, :class:`~robotcal.model.Motors`).
    deadband : float
        Velocity below which the Coulomb column is 0 (rad/s or m/s): at rest ``sign(qd)`` is
        noise. Default 0: only an exact zero.

    Returns
    -------
    ndarray, shape (N, n, K) or (n, K)
        K = 10 per chain row (:data:`~robotcal.model.INERTIA_FIELDS`), then 4 per row with
        ``friction`` (:data:`~robotcal.model.FRICTION_FIELDS`): the columns of
        :func:`~robotcal.model.dynamic_names`. Entry ``[s, c, k]`` is the torque of column c
        (N m, or N) per SI unit of parameter k. Equal to MuJoCo's ``mj_inverse`` times the
        parameters (``tests/test_regressor.py``).

    Raises
    ------
    DataError
        For arrays of the wrong shape, non-finite values, a bad ``gravity`` or ``deadband``.
    """
    chain = _chain_of(model)
    qa, single = _check_q(chain, q)
    va, aa = _check_rates(chain, qa, qd, qdd)
    phi, g = _check_params(chain, params), _check_gravity(gravity)
    if not (np.isfinite(deadband) and deadband >= 0):
        raise DataError(f"deadband= must be a finite non-negative velocity, got {deadband!r}")
    Yt = _fill(chain, qa, va, aa, phi, g, friction, deadband)  # filled along samples, returned as its (N, n, K) view
    Y = Yt.transpose(2, 0, 1)
    extra = [t.family.torque_columns(va, aa, deadband) for t in chain.terms if t.family.torques] if friction else []
    if extra:  # families acting on the torques (a coupled wrist's motors): their columns after the friction's
        Y = np.concatenate([Y, *extra], axis=2)
    return Y[0] if single else Y


def joint_torques(
    model: RobotModel,
    q: ArrayLike,
    qd: ArrayLike,
    qdd: ArrayLike,
    params: ArrayLike | None = None,
    *,
    dynamic: ArrayLike | None = None,
    gravity: ArrayLike = STANDARD_GRAVITY,
    friction: bool = True,
    deadband: float = 0.0,
) -> NDArray[np.float64]:
    """Inverse dynamics: the joint torques (N, n) of a trajectory, ``torque_regressor(...) @ dynamic``.

    Parameters
    ----------
    model : RobotModel
    q, qd, qdd, params, gravity, friction, deadband
        As :func:`torque_regressor`.
    dynamic : array_like, shape (K,), optional
        The dynamic parameters in the order of :func:`~robotcal.model.dynamic_names`; default
        the model's (:func:`~robotcal.model.inertial_parameters`).

    Returns
    -------
    ndarray, shape (N, n) or (n,)
        N m (revolute columns) or N (prismatic).

    Raises
    ------
    ModelError
        When ``dynamic`` is None and a link has no inertial.
    DataError
        For ``dynamic`` of the wrong length, and as :func:`torque_regressor`.
    """
    K = len(dynamic_names(model, friction))
    pi = inertial_parameters(model, friction) if dynamic is None else np.asarray(dynamic, dtype=float)
    if pi.shape != (K,) or not np.all(np.isfinite(pi)):
        raise DataError(f"dynamic= must be {K} finite numbers (dynamic_names(model)), got shape {pi.shape}")
    return torque_regressor(model, q, qd, qdd, params, gravity=gravity, friction=friction, deadband=deadband) @ pi

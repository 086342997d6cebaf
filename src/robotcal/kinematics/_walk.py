"""The motion-by-motion walk of a chain (:mod:`robotcal.kinematics._chain`): every pose's frame carried through
the chain's motions in turn, and the Jacobians' columns added motion by motion. Chains without a plan of segments
(shifted parameters, coupled offsets), a mimic follower's at few poses, link frames, and joint Jacobians of many
poses take it."""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robotcal.kinematics._segments import Plan, assembled, motion_columns
from robotcal.kinematics._shifts import Shifts
from robotcal.model import TRANS_X

Chain = Any  # robotcal.kinematics._chain.Chain, which imports this module

# Columns mixed by a rotation about x, y, z: R @ Rot_k(c, s) updates (a, b) to (c a + s b, c b - s a).
_PAIRS = ((1, 2), (2, 0), (0, 1))

STACK_POSES = 256
"""Up to this many poses the Jacobian's cross products are computed in one call."""


@dataclass(frozen=True)
class _Motion:
    kind: int
    param: int = -1  # index in the parameter vector, -1 for a fixed transform
    joint: int = -1  # joint whose value adds to the parameter, -1 for none
    fixed: NDArray[np.float64] | None = None


@dataclass(frozen=True, kw_only=True)
class _Joints:
    """The joint values of a batch of readings and their derivatives, as the families make them.

    ``value`` (N, n) is ``q * scale + offset``; ``rate`` is ``d value / d reading``: None (1),
    shape (n,) or (N, n); ``partials[c]`` lists (parameter position, factor (N, 1)) moving column c,
    and ``moved`` holds the same as arrays: columns (K,), parameter positions (K,), factors (N, K).
    """

    value: NDArray[np.float64]
    rate: NDArray[np.float64] | None
    moved: tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]] | None = None
    coupled: NDArray[np.float64] | None = None
    """(N, n, n) ``d value_i / d reading_j`` when some offset depends on other readings (``rate`` is then None)."""

    @functools.cached_property
    def partials(self) -> tuple[list[tuple[int, NDArray[np.float64]]], ...]:
        """Per column of q: the (parameter position, factor (N, 1)) pairs of ``moved`` (the walk's form, made when asked)."""
        cols: tuple[list[tuple[int, NDArray[np.float64]]], ...] = tuple([] for _ in range(self.value.shape[1]))
        if self.moved is not None:
            c, i, f = self.moved
            for k, (ck, ik) in enumerate(zip(c.tolist(), i.tolist())):
                cols[ck].append((ik, f[:, k, None]))
        return cols


_Axis = tuple[_Motion, NDArray[np.float64], NDArray[np.float64]]  # motion, its unit axis u and point o (world)


def _walk(
    chain: Chain,
    q: NDArray[np.float64],
    params: NDArray[np.float64],
    need_axes: bool,
    links: bool,
    shift: Shifts | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64], list[_Axis], list[NDArray], list[NDArray]]:
    """Apply the chain's motions to every pose: tool (R (N, 3, 3), p (N, 3)), motion axes, link frames.

    ``q`` (N, rows) holds every row's joint value (mimic followers expanded); ``shift`` the
    per-pose shifts of parameter values (:func:`~robotcal.kinematics._shifts.shifts`).
    """
    N = q.shape[0]
    R = np.broadcast_to(np.eye(3), (N, 3, 3)).copy()
    p = np.zeros((N, 3))
    axes: list[_Axis] = []
    link_R, link_p = [], []
    link_set = set(chain.link_ends)
    for idx, m in enumerate(chain.motions):
        if m.fixed is not None:  # kind FIXED
            p = p + R @ m.fixed[:3, 3]
            R = R @ m.fixed[:3, :3]
        else:
            moved = shift is not None and m.param in shift
            base = params[m.param] + shift[m.param][0] if moved else params[m.param]  # type: ignore[index]
            v = base + q[:, m.joint] if m.joint >= 0 else base
            k, per_pose = m.kind % 3, m.joint >= 0 or moved
            if m.kind < TRANS_X:
                if per_pose or v != 0.0:
                    a, b = _PAIRS[k]
                    c, s = np.cos(v), np.sin(v)
                    if per_pose:
                        c, s = c[:, None], s[:, None]
                    Ra, Rb = R[:, :, a].copy(), R[:, :, b]
                    R[:, :, a] = c * Ra + s * Rb
                    R[:, :, b] = c * Rb - s * Ra
            elif per_pose:
                p = p + R[:, :, k] * v[:, None]
            elif v != 0.0:
                p = p + R[:, :, k] * v
            if need_axes:
                axes.append((m, R[:, :, k].copy(), p.copy()))
        if links and idx in link_set:
            link_R.append(R.copy())
            link_p.append(p.copy())
    return R, p, axes, link_R, link_p


def _add_columns(
    chain: Chain,
    axes: list[_Axis],
    p: NDArray[np.float64],
    joints: _Joints,
    gains: NDArray[np.float64],
    Jp: NDArray[np.float64] | None,
    Jq: NDArray[np.float64] | None,
    shift: Shifts | None = None,
    where: NDArray[np.int64] | None = None,
) -> None:
    """Add every motion's column to the parameter (Jp, (N, 6, P)) and joint (Jq, (N, 6, n)) Jacobians.

    ``joints`` holds the corrected joint values (N, n), their rate per reading and the joint
    families' partials; ``gains`` (rows,) the rows' multipliers; ``shift`` the parameters whose
    value others shift per pose (each adds the motion's column times its factor); ``where`` (P,) the column
    of Jp of each parameter, -1 for one not asked (Jp then has only the asked columns, (N, 6, k)).
    """
    N = p.shape[0]
    # Every rotation's column is u x (p - o). For few poses, one cross product over all of them,
    # shape (M, N, 3), saves the per-call overhead; for many, stacking would cost more than it saves.
    rot = [a for a in axes if a[0].kind < TRANS_X]
    stacked = (
        iter(np.cross(np.stack([u for _, u, _ in rot]), p[None] - np.stack([o for _, _, o in rot])))
        if rot and N <= STACK_POSES
        else None
    )
    for m, u, o in axes:
        cols = _motion_targets(chain, m, joints, gains, Jp, Jq, shift)
        if where is not None:
            cols = [(J, i if J is not Jp or i < 0 else int(where[i]), g) for J, i, g in cols]
        if m.kind < TRANS_X:
            cross = next(stacked) if stacked is not None else None
            if all(J is None or i < 0 for J, i, _ in cols):
                continue
            col_p, col_w = (cross if cross is not None else np.cross(u, p - o)), u
        else:
            col_p, col_w = u, None
        for J, i, g in cols:
            if J is None or i < 0:
                continue
            J[:, :3, i] += col_p if g is None else g * col_p
            if col_w is not None and J.shape[1] == 6:
                J[:, 3:, i] += col_w if g is None else g * col_w


def _motion_targets(
    chain: Chain,
    m: _Motion,
    joints: _Joints,
    gains: NDArray[np.float64],
    Jp: NDArray[np.float64] | None,
    Jq: NDArray[np.float64] | None,
    shift: Shifts | None,
) -> list[tuple[NDArray[np.float64] | None, int, Any]]:
    """Where motion ``m``'s column goes: (Jacobian, column, factor or None) for its parameter, the parameters
    shifting it, its joint's column of q and the joint families' parameters moving that joint."""
    rate = joints.rate
    cols: list[tuple[NDArray[np.float64] | None, int, Any]] = [(Jp, m.param, None)]
    if shift is not None and m.param in shift:
        cols += [(Jp, i, f) for i, f in shift[m.param][1]]
    if m.joint >= 0:  # the joint's own motion: its column of q, scaled by a row multiplier and the rate
        c, follows = int(chain.source[m.joint]), chain.row_param[m.joint] >= 0
        mult = gains[m.joint] if follows else None
        if rate is None:
            dq = mult  # d value / d reading
        else:
            dq = (rate[c] if rate.ndim == 1 else rate[:, c, None]) * (1.0 if mult is None else mult)
        cols.append((Jq, c, dq))
        if follows:  # d value / d multiplier = the leader's corrected value
            cols.append((Jp, int(chain.row_param[m.joint]), joints.value[:, c, None]))
        # d value / d a joint family's parameter (a gain: the reading), times a follower's multiplier
        if Jp is not None:
            cols += [(Jp, i, f * (1.0 if mult is None else mult)) for i, f in joints.partials[c]]
    return cols


def _walk_jacobians(
    chain: Chain,
    plan: Plan | None,
    axes: list[_Axis],
    p: NDArray[np.float64],
    joints: _Joints,
    gains: NDArray[np.float64],
    shift: Shifts | None,
    param_jac: bool,
    joint_jac: bool,
    position_only: bool,
    cols: NDArray[np.int64] | None,
) -> tuple[NDArray | None, NDArray | None]:
    """The parameter and joint Jacobians (N, 3 or 6, P or k; N, 3 or 6, n) from the walk's axes and tool points."""
    N, rows = p.shape[0], 3 if position_only else 6
    if plan is not None and axes and N <= STACK_POSES:  # the columns at once, from the walk's axes
        U, O = np.stack([u for _, u, _ in axes], axis=2), np.stack([o for _, _, o in axes], axis=2)  # (N, 3, M)
        G = motion_columns(plan, U.T, O.T, p.T, rows)
        return assembled(plan, G, joints.moved, joints.rate, param_jac, joint_jac, cols)
    where = None
    if cols is not None:
        where = np.full(chain.n_params, -1, dtype=np.int64)
        where[cols] = np.arange(len(cols))
    Jp = np.zeros((N, rows, chain.n_params if cols is None else len(cols))) if param_jac else None
    Jq = np.zeros((N, rows, chain.n_joints)) if joint_jac else None
    _add_columns(chain, axes, p, joints, gains, Jp, Jq, shift, where)
    if Jq is not None and joints.coupled is not None:  # columns per value, times d value / d reading
        Jq = Jq @ joints.coupled
    return Jp, Jq

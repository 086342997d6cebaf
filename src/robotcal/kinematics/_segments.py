r"""The chain's kinematics by segments: the products that do not depend on the pose taken once per call.

Between two joint motions a chain's elementary motions depend on the parameters only, so the
chain is

.. math:: T(q) = C_0\,M_1(v_1)\,C_1\,M_2(v_2) \cdots M_n(v_n)\,C_n

with :math:`C_s` the product of segment s's motions (fixed transforms, parameter motions: one
4 x 4 per segment, the same for every pose) and :math:`M_j(v_j)` row j's joint motion, whose
value :math:`v_j` is its parameter plus the row's joint value. A call builds every motion's
4 x 4 at once from its kind (``A0 + cos v Ac + sin v As + v Av``), multiplies each segment's
(a few matrix products over all segments at once, kept for the parameters of the last call),
then takes the n joints' products over the poses: 2 n batched products, where the motion-by-motion
walk of :mod:`robotcal.kinematics._chain` takes a dozen numpy calls per motion.

For the Jacobian each motion's unit axis ``u`` and point ``o`` in the world frame come from the
frame at its segment's start (:math:`E_s = C_0 M_1 \cdots C_{s-1} M_s`) times the motion's place
in its segment, one product for all of them; the columns ``u x (p - o)`` (a rotation) or ``u``
(a translation), and ``u`` or 0 for the angular rate, are summed per parameter by one matrix
product with the chain's incidence matrix (motion to parameter), and the joint families'
partials (the encoder gains) added per family.

A :class:`Plan` holds the index arrays, made once per chain (:func:`plan_of`); a chain it does
not fit (a mimic follower, a row with other than one joint motion, rows not in the order of ``q``'s columns) keeps the walk.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robotcal.model import FIXED, TRANS_X

_PAIRS = ((1, 2), (2, 0), (0, 1))


def _bases(kinds: NDArray[np.int64], fixed: NDArray[np.float64]) -> NDArray[np.float64]:
    """Basis matrices (4, K, 4, 4) of K elementary motions: ``A0, Ac, As, Av`` with
    ``T(v) = A0 + cos(v) Ac + sin(v) As + v Av``; a fixed motion's A0 is its transform ``fixed[i]``."""
    K = len(kinds)
    out = np.zeros((4, K, 4, 4))
    out[0] = np.eye(4)
    for i, kind in enumerate(kinds.tolist()):
        if kind == FIXED:
            out[0, i] = fixed[i]
        elif kind < TRANS_X:
            a, b = _PAIRS[kind % 3]
            out[0, i, a, a] = out[0, i, b, b] = 0.0
            out[1, i, a, a] = out[1, i, b, b] = 1.0
            out[2, i, a, b], out[2, i, b, a] = -1.0, 1.0
        else:
            out[3, i, kind % 3, 3] = 1.0
    return out


def _transforms(bases: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
    """The elementary transforms (..., K, 4, 4) of values ``v`` (..., K) with basis ``bases`` (4, K, 4, 4)."""
    v4 = v[..., None, None]
    return bases[0] + np.cos(v4) * bases[1] + np.sin(v4) * bases[2] + v4 * bases[3]


@dataclass(frozen=True, eq=False, kw_only=True)
class Plan:
    """A chain's motions grouped into constant segments and joint motions, as index arrays.

    Attributes
    ----------
    n_seg, lmax : int
        Segments (rows + 1) and the most constant motions in one.
    seg, slot : ndarray of int, shape (Mc,)
        Segment and place in it of every constant motion (fixed or parameter motion).
    const_param : ndarray of int, shape (Mc,)
        Parameter of each constant motion, -1 for a fixed one.
    const_bases : ndarray, shape (4, Mc, 4, 4)
    joint_param : ndarray of int, shape (rows,)
        Parameter of each row's joint motion (its offset), -1 for none.
    joint_bases : ndarray, shape (4, rows, 4, 4)
    moving : ndarray of int, shape (3, Mv)
        Per moving motion (a parameter or a joint in it, chain order, so grouped by segment): its
        segment, its place in it (-1 for the joint motion that starts it) and its kind.
    bounds : ndarray of int, shape (n_seg + 1,)
        The moving motions of segment s are ``bounds[s]:bounds[s + 1]``.
    rot : ndarray of bool, shape (Mv,)
        Whether the motion is a rotation.
    trans : ndarray of int
        The positions of the translations among the moving motions.
    incidence : ndarray, shape (Mv, P)
        1 where a motion's value is a parameter.
    joint_cols : ndarray of int, shape (rows,)
        Position of each row's joint motion among the moving ones.
    joint_use : tuple of tuple of int, shape (rows,)
        Per joint: the bases its motion uses (0 and 1, 2 for a rotation; 0 and 3 for a translation).
    joint_stacks : tuple of ndarray, shape (rows,), each (4 u, 4)
        Per joint: those bases, each transposed, stacked (the frames laid out by column, :func:`segment_frames`).
    layout : _Layout
        Where the parameters' values go in the segments' motions (:func:`constants`).
    """

    n_seg: int
    lmax: int
    seg: NDArray[np.int64]
    slot: NDArray[np.int64]
    const_param: NDArray[np.int64]
    const_kind: NDArray[np.int64]
    const_bases: NDArray[np.float64]
    joint_param: NDArray[np.int64]
    joint_kind: NDArray[np.int64]
    joint_bases: NDArray[np.float64]
    moving: NDArray[np.int64]
    bounds: NDArray[np.int64]
    rot: NDArray[np.bool_]
    trans: NDArray[np.int64]
    incidence: NDArray[np.float64]
    joint_cols: NDArray[np.int64]
    joint_use: tuple[tuple[int, ...], ...] = ()
    joint_stacks: tuple[NDArray[np.float64], ...] = ()
    layout: _Layout | None = None
    direct: bool = True
    """Whether ``q``'s columns are the rows' values; False for a chain with a mimic follower (or rows not in the order
    of ``q``'s columns), whose plan only the chunks of many poses take (:mod:`robotcal.kinematics._poses`), from
    the rows' values and the partials per row."""
    _last: list[tuple[bytes, Constants]] = field(default_factory=list)
    _picks: dict[bytes, NDArray[np.int64]] = field(default_factory=dict)
    _buffers: dict[tuple[int, ...], list[Any]] = field(default_factory=dict)
    """The chunk buffers of :mod:`robotcal.kinematics._poses`, kept between calls (fresh memory costs more than
    the arithmetic on it), one free set per shape; a set in use is taken out, so threads never share one."""


@dataclass(frozen=True, eq=False, kw_only=True)
class _Layout:
    """What :func:`constants` writes where: the segments' motions at no parameter (n_seg, lmax, 4, 4), the
    parameters of the rotations (Kr,) and translations (Kt,) among them with the flat positions of their
    entries (cos at (a, a) and (b, b), -sin at (a, b), sin at (b, a): (4, Kr); the value: (Kt,)), and the
    moving motions' axes and points with the joints' filled in (Mv, 2, 4), the others' places in ``cum``; and
    which of the bases ``A0, Ac, As, Av`` the joints' motions use (``joint_terms``)."""

    template: NDArray[np.float64]
    joint_terms: tuple[int, ...]
    rot_param: NDArray[np.int64]
    rot_flat: NDArray[np.int64]
    trans_param: NDArray[np.int64]
    trans_flat: NDArray[np.int64]
    cols: NDArray[np.float64]
    which: NDArray[np.int64]
    seg: NDArray[np.int64]
    slot: NDArray[np.int64]
    axis: NDArray[np.int64]


def _layout(plan: Plan) -> _Layout:
    """The plan's :class:`_Layout`."""
    fixed = plan.const_param < 0
    template = np.broadcast_to(np.eye(4), (plan.n_seg, plan.lmax, 4, 4)).copy()
    template[plan.seg, plan.slot] = np.where(
        fixed[:, None, None], _transforms(plan.const_bases, np.zeros(len(fixed))), plan.const_bases[0]
    )
    base = (plan.seg * plan.lmax + plan.slot) * 16  # each motion's first flat entry
    rot = ~fixed & (plan.const_kind < TRANS_X) & (plan.const_kind != FIXED)
    trans = ~fixed & (plan.const_kind >= TRANS_X)
    a, b = (np.array([_PAIRS[k % 3][i] for k in plan.const_kind[rot].tolist()], dtype=np.int64) for i in (0, 1))
    r0 = base[rot]
    seg, slot, kind = plan.moving
    cols = np.zeros((len(kind), 2, 4))
    joint = slot < 0
    cols[joint, 0, kind[joint] % 3] = 1.0  # a joint motion's axis is its own frame's, through its origin
    cols[joint, 1, 3] = 1.0
    which = np.flatnonzero(~joint)
    return _Layout(
        template=template, rot_param=plan.const_param[rot], trans_param=plan.const_param[trans],
        joint_terms=tuple(sorted({b for u in plan.joint_use for b in u})),
        rot_flat=np.stack([r0 + 5 * a, r0 + 5 * b, r0 + 4 * a + b, r0 + 4 * b + a]),
        trans_flat=base[trans] + 4 * (plan.const_kind[trans] % 3) + 3,
        cols=cols, which=which, seg=seg[which], slot=slot[which], axis=kind[which] % 3,
    )  # fmt: skip


def make_plan(chain: Any) -> Plan | None:
    """The segments of ``chain`` (a :class:`~robotcal.kinematics._chain.Chain`, being made), or None when a row has
    other than one joint motion (a chain with a mimic follower gets one that is not :attr:`Plan.direct`)."""
    rows = len(chain.link_ends)
    joints = [i for i, m in enumerate(chain.motions) if m.joint >= 0]
    if [chain.motions[i].joint for i in joints] != list(range(rows)):
        return None
    direct = not chain.has_mimic and chain.source.tolist() == list(range(rows)) and chain.n_joints == rows
    seg_of, slot_of, consts, kinds = [], [], [], []
    s, count, lmax = 0, 0, 1
    moving: list[tuple[int, int, int, bool]] = []  # (segment, slot, parameter, rotation)
    for i, m in enumerate(chain.motions):
        if m.joint >= 0:
            s, count = s + 1, 0
            moving.append((s, -1, m.param, m.kind < TRANS_X))
            kinds.append(m.kind)
            continue
        consts.append(i)
        seg_of.append(s)
        slot_of.append(count)
        if m.param >= 0:
            moving.append((s, count, m.param, m.kind < TRANS_X))
            kinds.append(m.kind)
        count += 1
        lmax = max(lmax, count)
    place = np.array([[sg for sg, *_ in moving], [sl for _, sl, *_ in moving], kinds], dtype=np.int64).reshape(3, -1)
    incidence = np.zeros((len(moving), chain.n_params))
    for k, (_, _, p, _) in enumerate(moving):
        if p >= 0:
            incidence[k, p] = 1.0
    ck = np.array([chain.motions[i].kind for i in consts], dtype=np.int64)
    fixed = np.array([np.eye(4) if chain.motions[i].fixed is None else chain.motions[i].fixed for i in consts])
    jk = np.array([chain.motions[i].kind for i in joints], dtype=np.int64)
    jb = _bases(jk, np.zeros((rows, 4, 4)))
    use = tuple((0, 1, 2) if kind < TRANS_X else (0, 3) for kind in jk.tolist())
    plan = Plan(
        n_seg=rows + 1, lmax=lmax, seg=np.array(seg_of, dtype=np.int64), slot=np.array(slot_of, dtype=np.int64),
        const_param=np.array([chain.motions[i].param for i in consts], dtype=np.int64), const_kind=ck,
        const_bases=_bases(ck, fixed.reshape(-1, 4, 4)),
        joint_param=np.array([chain.motions[i].param for i in joints], dtype=np.int64), joint_kind=jk,
        joint_bases=jb, moving=place, joint_use=use, direct=direct,
        joint_stacks=tuple(np.swapaxes(jb[list(u), j], -1, -2).reshape(-1, 4) for j, u in enumerate(use)),
        bounds=np.searchsorted(place[0], np.arange(rows + 2)),
        rot=np.array([r for *_, r in moving], dtype=bool), incidence=incidence,
        trans=np.array([k for k, mv in enumerate(moving) if not mv[3]], dtype=np.int64),
        joint_cols=np.array([k for k, mv in enumerate(moving) if mv[1] == -1], dtype=np.int64),
    )  # fmt: skip
    return replace(plan, layout=_layout(plan))


def _values(index: NDArray[np.int64], params: NDArray[np.float64]) -> NDArray[np.float64]:
    """``params[index]``, 0 where the index is -1."""
    return np.where(index >= 0, params[np.maximum(index, 0)], 0.0)


@dataclass(frozen=True, eq=False, kw_only=True)
class Constants:
    """What one parameter vector fixes in a plan (:func:`constants`): kept for the parameters of the last call.

    Attributes
    ----------
    C : ndarray, shape (n_seg, 4, 4)
        The segments' products.
    cols : ndarray, shape (Mv, 2, 4)
        The moving motions' axes (4-vectors, 0 last) and points (1 last) in their segment's start frame.
    offsets : ndarray, shape (rows,)
        Each joint motion's parameter (its offset; 0 for none), added to the joint's value.
    """

    C: NDArray[np.float64]
    cols: NDArray[np.float64]
    offsets: NDArray[np.float64]
    _made: dict[str, Any] = field(default_factory=dict)

    def spread(self, plan: Plan) -> NDArray[np.float64]:
        """``cols`` laid out against every segment's start frame at once, shape (Mv * 2, n_seg * 4): the block
        of motion k in the columns of its segment, so that one product gives every axis and point."""
        if "spread" not in self._made:
            seg = plan.moving[0]
            out = np.zeros((len(seg), 2, plan.n_seg, 4))
            out[np.arange(len(seg)), :, seg] = self.cols
            self._made["spread"] = out.reshape(len(seg) * 2, plan.n_seg * 4)
        return self._made["spread"]

    def through(self, plan: Plan) -> tuple[NDArray[np.float64], ...]:
        """Per joint j the used bases of its motion times the next segment's product, transposed and stacked for
        frames laid out by column (:func:`segment_frames`): ``(A_i C_{j+1})^T`` over ``plan.joint_use[j]``,
        each shape (4 u, 4)."""
        if "through" not in self._made:
            AC = np.swapaxes(plan.joint_bases.swapaxes(0, 1) @ self.C[1:, None], -1, -2)  # (rows, 4, 4, 4)
            self._made["through"] = tuple(AC[j, list(u)].reshape(-1, 4) for j, u in enumerate(plan.joint_use))
        return self._made["through"]


def constants(plan: Plan, params: NDArray[np.float64]) -> Constants:
    """The segments' products and the moving motions' axes and points at ``params`` (P,); the last call's are
    kept (an inverse kinematics or a trial step calls again with the same parameters)."""
    key = params.tobytes()
    last = plan._last[-1:]  # one read: another thread may replace it
    if last and last[0][0] == key:
        return last[0][1]
    lay = plan.layout
    assert lay is not None
    cum = lay.template.copy()
    flat = cum.reshape(-1)
    v = params[lay.rot_param]
    c, sn = np.cos(v), np.sin(v)
    flat[lay.rot_flat[0]] = c
    flat[lay.rot_flat[1]] = c
    flat[lay.rot_flat[2]] = -sn
    flat[lay.rot_flat[3]] = sn
    flat[lay.trans_flat] = params[lay.trans_param]
    for k in range(1, plan.lmax):
        cum[:, k] = cum[:, k - 1] @ cum[:, k]
    cols = lay.cols.copy()  # per moving motion: its axis (4-vector, 0 last) and point (1 last)
    cols[lay.which, 0] = cum[lay.seg, lay.slot, :, lay.axis]
    cols[lay.which, 1] = cum[lay.seg, lay.slot, :, 3]
    out = Constants(C=cum[:, -1], cols=cols, offsets=_values(plan.joint_param, params))
    plan._last[:] = [(key, out)]
    return out


SMALL = 32
"""Up to this many poses the joints' products are batched 4 x 4 products; above it the frames are laid out by
column (``Fc[j, i, n] = F[n][i, j]``), so that a joint's motion and the next segment's product are one BLAS call
on contiguous rows of the poses."""


_EYE_BY_COLUMN = np.eye(4)[:, :, None]


def _by_column(
    plan: Plan, k: Constants, v: NDArray[np.float64], starts: bool
) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
    """:func:`segment_frames` for many poses: the tool frames and start frames laid out by column,
    (4, 4, N) and (n_seg, 4, 4, N), from the joints' values ``v`` (N, rows).

    A joint's motion ``A0 + cos v Ac + sin v As + v Av`` acts on the frames by column as one product of the
    used bases (transposed, stacked) with them, then the sum weighted by ``cos v``, ``sin v`` or ``v``; without
    start frames, the next segment's product is folded into the bases (:meth:`Constants.through`)."""
    N = v.shape[0]
    cs = {1: np.cos(v.T), 2: np.sin(v.T), 3: v.T}  # (rows, N)
    Fc = k.C[0].T[:, :, None].repeat(N, axis=2).reshape(4, 4 * N)
    Ec = np.empty((plan.n_seg, 4, 4 * N)) if starts else None
    if Ec is not None:
        Ec[0] = _EYE_BY_COLUMN.repeat(N, axis=2).reshape(4, 4 * N)  # the world frame
    stacks = plan.joint_stacks if starts else k.through(plan)
    for j, use in enumerate(plan.joint_use):
        out = _weighted(stacks[j] @ Fc, use, cs, j, N)
        if Ec is not None:
            Ec[j + 1] = out
            Fc = k.C[j + 1].T @ out
        else:
            Fc = out
    return Fc.reshape(4, 4, N), None if Ec is None else Ec.reshape(plan.n_seg, 4, 4, N)


def _weighted(
    Z: NDArray[np.float64], use: tuple[int, ...], cs: dict[int, NDArray[np.float64]], j: int, N: int
) -> NDArray[np.float64]:
    """``Z[0] + sum_b w_b Z[b]`` (4, 4 N) of the stacked products ``Z`` (4 u, 4 N), with ``w_b`` joint j's
    cosine, sine or value per pose (``cs[b][j]``, (N,))."""
    Z4 = Z.reshape(len(use), 4, 4, N)
    out = Z4[0].copy()
    for b, z in zip(use[1:], Z4[1:]):
        out += z * cs[b][j]
    return out.reshape(4, 4 * N)


def _joint_transforms(plan: Plan, v: NDArray[np.float64]) -> NDArray[np.float64]:
    """The joints' motions (N, rows, 4, 4) at values ``v`` (N, rows): :func:`_transforms` with only the bases the
    chain's joints use (no ``v Av`` term when every joint turns, no cos and sin when every joint slides)."""
    if plan.layout is None or plan.layout.joint_terms == (0, 1, 2, 3):
        return _transforms(plan.joint_bases, v)
    v4 = v[..., None, None]
    b = plan.joint_bases
    if plan.layout.joint_terms == (0, 1, 2):
        return b[0] + np.cos(v4) * b[1] + np.sin(v4) * b[2]
    return b[0] + v4 * b[3]


def segment_frames(
    plan: Plan, q_rows: NDArray[np.float64], params: NDArray[np.float64], starts: bool
) -> tuple[NDArray[np.float64], NDArray[np.float64] | None, Constants]:
    """Tool frames (N, 4, 4), the segments' start frames laid out by column (n_seg, 4, 4, N: ``E[s, j, i, n]``
    is element (i, j) of pose n's) when ``starts``, and the parameters' constants, of rows' joint values
    ``q_rows`` (N, rows)."""
    k = constants(plan, params)
    C = k.C
    N = q_rows.shape[0]
    v = k.offsets + q_rows  # (N, rows)
    if N > SMALL:
        Fc, Ec = _by_column(plan, k, v, starts)
        return Fc.transpose(2, 1, 0), Ec, k
    F = C[None, 0].repeat(N, axis=0)  # (N, 4, 4): the same products as a broadcast, without broadcast_to's cost
    Mj = _joint_transforms(plan, v)  # (N, rows, 4, 4)
    if not starts:
        H = Mj @ C[1:]
        for j in range(plan.n_seg - 1):
            F = F @ H[:, j]
        return F, None, k
    E = np.empty((plan.n_seg, N, 4, 4))
    E[0] = np.eye(4)
    for j in range(plan.n_seg - 1):
        E[j + 1] = F @ Mj[:, j]
        F = E[j + 1] @ C[j + 1]
    return F, E.transpose(0, 3, 2, 1), k


def columns(
    plan: Plan,
    F: NDArray[np.float64],
    E: NDArray[np.float64],
    k: Constants,
    rows: int,
    motions: NDArray[np.int64] | None = None,
) -> NDArray[np.float64]:
    """Every moving motion's Jacobian column (Mv, rows, N), or only those of ``motions`` (sorted positions among
    the moving motions, :func:`picked`; (len(motions), rows, N)): position rows ``u x (p - o)`` or ``u``, then
    (``rows`` 6) the angular rate ``u`` or 0, from the tool frames ``F`` (N, 4, 4), the start frames ``E`` laid
    out by column (n_seg, 4, 4, N) and the motions' axes and points (``k.cols``)."""
    n_seg, N = E.shape[0], E.shape[-1]
    S = k.spread(plan)
    if motions is not None:  # the rows of the motions asked for: their axes and points only
        S = _spread_rows(plan, k, motions)
    Y = (S @ E.reshape(n_seg * 4, 4 * N)).reshape(len(S) // 2, 2, 4, N)  # world axes and points
    return motion_columns(plan, Y[:, 0, :3], Y[:, 1, :3], F[:, :3, 3].T, rows, motions)


def motion_columns(
    plan: Plan,
    U: NDArray[np.float64],
    O: NDArray[np.float64],
    p: NDArray[np.float64],
    rows: int,
    motions: NDArray[np.int64] | None = None,
) -> NDArray[np.float64]:
    """Every moving motion's Jacobian column (Mv, rows, N) from its world axis ``U`` and point ``O`` (Mv, 3, N)
    and the tool points ``p`` (3, N): position rows ``u x (p - o)`` or ``u``, then (``rows`` 6) ``u`` or 0;
    with ``motions``, ``U`` and ``O`` are those motions' only."""
    trans = plan.trans if motions is None else np.flatnonzero(~plan.rot[motions])
    D = p[None] - O
    G = np.empty((len(U), rows, p.shape[1]))
    for i in range(3):
        a, b = (i + 1) % 3, (i + 2) % 3
        np.subtract(U[:, a] * D[:, b], U[:, b] * D[:, a], out=G[:, i])
    G[trans, :3] = U[trans]
    if rows == 6:
        G[:, 3:] = U
        G[trans, 3:] = 0.0
    return G


def picked(
    plan: Plan,
    cols: NDArray[np.int64],
    moved: tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]] | None,
    joint_jac: bool,
) -> NDArray[np.int64]:
    """The moving motions (sorted positions, (K,)) whose columns reach the parameters ``cols`` (sorted, unique):
    the motions of those parameters, the joints a joint family's parameter among them moves (``moved``), and
    every joint's own motion with ``joint_jac``; kept per asked columns (a fit asks the same ones each time)."""
    key = (
        cols.tobytes() + (b"" if moved is None else moved[1].tobytes() + b"|" + moved[0].tobytes()) + bytes([joint_jac])
    )
    got = plan._picks.get(key)
    if got is not None:
        return got
    need = np.asarray(np.any(plan.incidence[:, cols] != 0, axis=1), dtype=bool)
    if moved is not None:
        need[plan.joint_cols[moved[0][np.isin(moved[1], cols)]]] = True
    if joint_jac:
        need[plan.joint_cols] = True
    if len(plan._picks) > 64:
        plan._picks.clear()
    plan._picks[key] = got = np.flatnonzero(need)
    return got


def assembled(
    plan: Plan,
    G: NDArray[np.float64],
    moved: tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]] | None,
    rate: NDArray[np.float64] | None,
    param_jac: bool,
    joint_jac: bool,
    cols: NDArray[np.int64] | None = None,
    motions: NDArray[np.int64] | None = None,
) -> tuple[NDArray[np.float64] | None, NDArray[np.float64] | None]:
    """The parameter (N, rows, P) and joint (N, rows, n) Jacobians of the moving motions' columns ``G``
    (Mv, rows, N): summed per parameter by the plan's incidence, plus the joint families' partials
    ``moved`` (columns of q (K,), parameter positions (K,), factors (N, K)); ``rate`` is d value / d reading
    (None: 1, shape (n,) or (N, n)). With ``cols`` (sorted, unique parameter positions, (k,)) the parameter
    Jacobian has only those columns (N, rows, k), from the columns ``G`` of the motions ``motions`` (:func:`picked`)."""
    jrow = plan.joint_cols
    inc = plan.incidence
    if motions is not None:
        where = np.full(len(plan.rot), -1)
        where[motions] = np.arange(len(motions))
        jrow, inc = where[jrow], inc[motions]
    Jp = Jq = None
    r, N = G.shape[1:]
    if param_jac:
        if cols is not None:
            inc = inc[:, cols]
        JT = (inc.T @ G.reshape(len(G), r * N)).reshape(inc.shape[1], r, N)  # (P, r, N)
        if moved is not None and (cols is None or len(cols)):  # a joint family's parameter moves its joint's
            c, i, f = moved  # value (a gain: by the reading)
            if cols is not None:  # only the partials of the columns asked for, at their places among them
                pos = np.minimum(np.searchsorted(cols, i), len(cols) - 1)
                keep = cols[pos] == i
                c, i, f = c[keep], pos[keep], f[:, keep]
            add = G[jrow[c]] * f.T[:, None, :]
            if len(set(i.tolist())) == len(i):
                JT[i] += add
            else:
                np.add.at(JT, i, add)  # repeated parameters add up
        Jp = np.ascontiguousarray(JT.transpose(2, 1, 0))
    if joint_jac:
        Jq = G[jrow].transpose(2, 1, 0)  # the joints' own columns
        Jq = (
            np.ascontiguousarray(Jq)
            if rate is None
            else Jq * (rate[None, None, :] if rate.ndim == 1 else rate[:, None, :])
        )
    return Jp, Jq


def _spread_rows(plan: Plan, k: Constants, motions: NDArray[np.int64]) -> NDArray[np.float64]:
    """The rows of :meth:`Constants.spread` of the moving motions ``motions`` (2 K, n_seg * 4), kept with ``k``."""
    S = k.spread(plan)
    key = "spread:" + motions.tobytes().hex()
    if key not in k._made:
        k._made[key] = S.reshape(len(k.cols), 2, S.shape[1])[motions].reshape(2 * len(motions), S.shape[1])
    return k._made[key]

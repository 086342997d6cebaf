r"""Many poses by segments, laid out pose-minor: the frames and the parameter Jacobian in chunks of poses.

For a parameter Jacobian of more than :data:`~robotcal.kinematics._chain.CHUNK_POSES` poses, and forward
kinematics of more than :data:`~robotcal.kinematics._segments.SMALL`, the chain's plan
(:mod:`robotcal.kinematics._segments`) is evaluated on chunks of :data:`POSE_CHUNK` poses, every array laid
out with the poses last, so that each numpy call runs over contiguous rows of the chunk:

* **frames** column by column: a segment's start frame ``E_s`` is four columns ``x, y, z, t`` of shape
  (3, n); the next segment's product is one product ``C_s^T`` (4 x 4) with them, and a joint's rotation
  mixes two columns by the cosine and sine of all its poses (a translation adds ``v`` times one column
  to ``t``);
* **columns** from a basis of six vectors per segment: with ``d_s = p - t_s`` (the tool point from the
  segment's origin) and ``X_sj = R_s e_j x d_s``, a rotation about axis ``a`` through point ``b`` (both
  in the segment's start frame, fixed by the parameters) has the column

  .. math:: (R_s a) \times (p - t_s - R_s b) = \sum_j a_j X_{sj} - \sum_j (a \times b)_j R_s e_j,

  and a translation ``sum_j a_j R_s e_j``: every parameter's column is a fixed combination of a few
  of these vectors (:func:`terms`: one for most, a handful at worst), gathered row by row and
  transposed once into the pose-major (n, rows, k) result. A joint's own column is one basis
  vector, so the joint families' partials (the encoder gains) are that vector times their factor.

A chain with a mimic follower (a plan that is not :attr:`~robotcal.kinematics._segments.Plan.direct`) comes
with every row's value and the partials per row. The chunk's buffers are kept with the plan between calls
(fresh memory costs more than the arithmetic on it). The results equal the motion-by-motion walk's to
rounding (tests/test_poses.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from robotcal.kinematics._segments import _PAIRS, Constants, Plan, constants
from robotcal.model import TRANS_X

POSE_CHUNK = 5000
"""Poses per chunk. Each chunk costs about 65 numpy calls, a few microseconds each on a loaded machine, so
chunks of fewer than a few thousand poses cost more in calls than they save in cache (iiwa 7, 10^4 poses,
one BLAS thread, load 11: 1.32-1.40 us a pose in chunks of 500, 1.18-1.26 of 1000, 1.12-1.16 of 2000,
1.03-1.07 of 5000, 1.06-1.07 of 10^4); a row of (3, n) floats is then not a multiple of 4 KiB (no cache-set
conflicts when the columns are transposed), and the buffers kept are about 2.7 KB a pose (13 MB)."""

_SLOTS = 7
"""Rows of the basis per segment: ``X_0, X_1, X_2`` (rotations' cross products), ``R e_0, R e_1, R e_2``
(the start frame's axes) and ``t`` (its origin)."""

_ZERO = 6
"""The basis row of segment 0's origin, the world's: zero in every pose."""

Moved = tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]


@dataclass(frozen=True, eq=False, kw_only=True)
class Terms:
    """Where the asked parameter columns come from, as rows of the basis (n_seg * 7, 3, n).

    ``first`` (k,) and ``first_coef`` (k,) give each column's first term (a zero column: coefficient 0),
    ``more`` the further terms ((columns, basis rows, coefficients), one entry per term rank), for the
    position rows and (``ang_*``, 6 rows only) the angular rows; ``part`` the joint families' partials
    (their positions among the asked columns (K',), their entries of ``moved`` (K',), the basis rows of
    their joints' position and angular columns (K',), the angular ones -1 for a translation)."""

    first: NDArray[np.int64]
    first_coef: NDArray[np.float64] | None
    more: tuple[tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]], ...]
    ang_first: NDArray[np.int64] | None
    ang_coef: NDArray[np.float64] | None
    ang_more: tuple[tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]], ...]
    part: _Partials | None


@dataclass(frozen=True, eq=False, kw_only=True)
class _Partials:
    """The joint families' partials among the asked columns: their positions ``at`` (K',), their entries of
    ``moved`` (``which``, K'), the basis rows of their joints' position and angular columns (``pos``, ``ang``,
    (K',); -1 for a translation's angular rows); ``span`` the slice of ``at`` when it is a run of columns
    no motion reaches (the gains: written, not added), else None."""

    at: NDArray[np.int64]
    which: NDArray[np.int64]
    pos: NDArray[np.int64]
    ang: NDArray[np.int64]
    span: slice | None


def _sparse(W: NDArray[np.float64]) -> tuple[NDArray[np.int64], NDArray[np.float64] | None, tuple]:
    """The nonzero entries of a weight matrix ``W`` (basis rows, k) by rank within each column: the first term
    of every column (row, coefficient; None for coefficients all 1) and the further ones."""
    col, row = np.nonzero(W.T)  # by column, then row
    start = np.searchsorted(col, np.arange(W.shape[1]))
    rank = np.arange(len(col)) - start[col]
    first = np.full(W.shape[1], _ZERO, dtype=np.int64)  # a column of no motion: the world origin's row, 0
    coef = np.ones(W.shape[1])
    lead = rank == 0
    first[col[lead]] = row[lead]
    coef[col[lead]] = W[row[lead], col[lead]]
    more = []
    for t in range(1, int(rank.max(initial=0)) + 1):
        sel = rank == t
        more.append((col[sel], row[sel], W[row[sel], col[sel]]))
    return first, (None if np.all(coef == 1.0) else coef), tuple(more)


def _weights(plan: Plan, k: Constants, motions: NDArray[np.int64]) -> tuple[NDArray, NDArray]:
    """Per moving motion of ``motions`` (K,): its position and angular columns as weights of the basis rows,
    (K, n_seg * 7) each (the module docstring's combinations)."""
    seg = plan.moving[0][motions]
    a, b = k.cols[motions, 0, :3], k.cols[motions, 1, :3]
    rot = plan.rot[motions]
    K, nb = len(motions), plan.n_seg * _SLOTS
    pos, ang = np.zeros((K, nb)), np.zeros((K, nb))
    rows = np.arange(K)[:, None]
    x_rows, r_rows = _SLOTS * seg[:, None] + np.arange(3), _SLOTS * seg[:, None] + 3 + np.arange(3)
    pos[rows, x_rows] = np.where(rot[:, None], a, 0.0)
    pos[rows, r_rows] = np.where(rot[:, None], -np.cross(a, b), a)
    ang[rows, r_rows] = np.where(rot[:, None], a, 0.0)
    return pos, ang


def _partials(
    plan: Plan, cols: NDArray[np.int64], moved: Moved, firsts: list[NDArray[np.int64]], more: tuple
) -> _Partials | None:
    """The :class:`_Partials` of the columns ``cols`` given the terms of the motions' columns (``firsts``, ``more``)."""
    c, par = moved[0], moved[1]
    at = np.minimum(np.searchsorted(cols, par), len(cols) - 1)
    keep = np.flatnonzero(cols[at] == par)
    if not len(keep):
        return None
    at = at[keep]
    kind = plan.joint_kind[c[keep]]
    base = _SLOTS * (c[keep] + 1) + kind % 3
    turns = kind < TRANS_X
    run = bool(np.all(np.diff(at) == 1))
    alone = all(np.all(f[at] == _ZERO) for f in firsts) and not any(np.isin(m[0], at).any() for m in more)
    span = slice(int(at[0]), int(at[-1]) + 1) if run and alone else None
    return _Partials(
        at=at, which=keep, pos=np.where(turns, base, base + 3), ang=np.where(turns, base + 3, -1), span=span
    )


def terms(
    plan: Plan, k: Constants, cols: NDArray[np.int64], motions: NDArray[np.int64], moved: Moved | None, rows: int
) -> Terms:
    """The :class:`Terms` of the parameter columns ``cols`` (sorted, unique) from the moving motions ``motions``
    (:func:`~robotcal.kinematics._segments.picked`) and the joint families' partials ``moved``, kept with ``k``."""
    key = (
        f"terms:{rows}:"
        + cols.tobytes().hex()
        + ("" if moved is None else (moved[0] * 65536 + moved[1]).tobytes().hex())
    )
    if key in k._made:
        return k._made[key]
    pos, ang = _weights(plan, k, motions)
    inc = plan.incidence[motions][:, cols]
    first, coef, more = _sparse(pos.T @ inc)
    a_first = a_coef = None
    a_more: tuple = ()
    if rows == 6:
        a_first, a_coef, a_more = _sparse(ang.T @ inc)
        if a_coef is None:
            a_coef = np.ones(len(cols))
    part = None
    if moved is not None and len(cols):
        part = _partials(plan, cols, moved, [first] + ([] if a_first is None else [a_first]), more + a_more)
    out = Terms(first=first, first_coef=coef, more=more, ang_first=a_first, ang_coef=a_coef, ang_more=a_more, part=part)
    k._made[key] = out
    return out


class _Work:
    """The buffers of one chunk width ``n``: the basis ``B`` (n_seg, 7, 3, n) with the world frame in segment 0,
    the tool frame (4, 3, n), the joints' cosines and sines (rows, n) and the scratch of ``k`` columns of
    ``rows`` rows (3 or 6; 0 for the frames alone: two segments of the basis, no columns)."""

    def __init__(self, plan: Plan, n: int, k: int, rows: int) -> None:
        self.key = (n, k, rows)
        seg = plan.n_seg if rows else 2
        self.B = np.empty((seg, _SLOTS, 3, n))
        self.B[0, 3:] = 0.0
        for j in range(3):
            self.B[0, 3 + j, j] = 1.0  # segment 0 starts at the world frame
        self.F = np.empty((4, 3, n))
        self.cos, self.sin = np.empty((n_rows := plan.n_seg - 1, n)), np.empty((n_rows, n))
        self.two = np.empty((2, 3, n))
        self.D = np.empty((seg, 3, n))
        self.X = np.empty((seg, 3, n))  # (n_seg, 3 axes, n): one component of the cross products
        self.G = np.empty((k, 3, n))
        self.A = np.empty((k, 3, n)) if rows == 6 else None


def _taken(plan: Plan, n: int, k: int, rows: int) -> _Work:
    """A free buffer set of this shape from the plan's (:attr:`Plan._buffers`), or a new one."""
    try:
        return plan._buffers.get((n, k, rows), []).pop()
    except IndexError:
        return _Work(plan, n, k, rows)


def _given_back(plan: Plan, w: _Work) -> None:
    """Keep ``w`` for the next call of its shape: one free set per shape, a few shapes (the last ones used)."""
    free = plan._buffers.setdefault(w.key, [])
    if not free:
        free.append(w)
    if len(plan._buffers) > 4:
        for key in list(plan._buffers)[:-4]:
            plan._buffers.pop(key, None)


def _turn(cols: NDArray[np.float64], kind: int, c: NDArray, s: NDArray, two: NDArray[np.float64]) -> None:
    """Apply a joint's motion of ``kind`` to the frame columns ``cols`` (4, 3, n) in place: a rotation mixes its
    two columns by the cosines ``c`` and sines ``s`` (n,), a translation adds ``c`` (the values) times its axis."""
    if kind >= TRANS_X:
        np.multiply(cols[kind % 3], c, out=two[0])
        cols[3] += two[0]
        return
    a, b = _PAIRS[kind % 3]
    lo, hi = min(a, b), max(a, b)
    pair = cols[lo : hi + 1 : hi - lo]  # (2, 3, n): columns lo and hi
    ia = 0 if a < b else 1
    np.multiply(pair, s, out=two)
    pair *= c
    pair[ia] += two[1 - ia]  # a' = c a + s b
    pair[1 - ia] -= two[ia]  # b' = c b - s a


def chunk_frames(plan: Plan, k: Constants, v: NDArray[np.float64], w: _Work, starts: bool) -> NDArray[np.float64]:
    """The tool frames of the chunk's joint values ``v`` (rows, n) as columns (4, 3, n), in ``w.F``; with
    ``starts``, every segment's start frame in the basis ``w.B[:, 3:]`` too (the tool frame otherwise passes
    through ``w.B[1]`` only)."""
    n = v.shape[1]
    kinds = plan.joint_kind.tolist()
    turns = [kd < TRANS_X for kd in kinds]
    if any(turns):
        np.cos(v, out=w.cos)
        np.sin(v, out=w.sin)
    if starts:  # each segment's start frame, then the tool's
        frames = [w.B[s, 3:] for s in range(1, len(kinds) + 1)] + [w.F]
    else:  # two buffers in turn, the last product into w.F
        frames = [(w.F, w.B[1, 3:])[(len(kinds) - s) % 2] for s in range(len(kinds) + 1)]
    frames[0][...] = k.C[0, :3].T[:, :, None]  # the base segment's product, every pose
    for j, kind in enumerate(kinds):
        E = frames[j]
        _turn(E, kind, w.cos[j] if turns[j] else v[j], w.sin[j], w.two)
        np.matmul(k.C[j + 1].T, E.reshape(4, 3 * n), out=frames[j + 1].reshape(4, 3 * n))
    return w.F


def _basis(w: _Work) -> None:
    """The cross products ``X_sj = R_s e_j x (p - t_s)`` of every segment into the basis ``w.B[:, :3]``."""
    np.subtract(w.F[3][None], w.B[:, 6], out=w.D)
    for i in range(3):
        i1, i2 = (i + 1) % 3, (i + 2) % 3
        np.multiply(w.B[:, 3:6, i1], w.D[:, None, i2], out=w.B[:, :3, i])
        np.multiply(w.B[:, 3:6, i2], w.D[:, None, i1], out=w.X)
        w.B[:, :3, i] -= w.X


def _gathered(
    flat: NDArray[np.float64],
    first: NDArray,
    coef: NDArray | None,
    more: tuple,
    out: NDArray[np.float64],
    tmp: NDArray[np.float64],
) -> None:
    """``out`` (k, 3, n): each column's basis rows of ``flat`` (n_seg * 7, 3, n) times their coefficients; the
    further terms column by column through ``tmp`` (3, n) (a fancy-indexed add costs ten times as much)."""
    np.take(flat, first, axis=0, out=out, mode="clip")
    if coef is not None:
        out *= coef[:, None, None]
    for cols, rows, c in more:
        for col, row, ck in zip(cols.tolist(), rows.tolist(), c.tolist()):
            np.multiply(flat[row], ck, out=tmp)
            out[col] += tmp


def _add_partials(part: _Partials, flat: NDArray[np.float64], factors: NDArray[np.float64], w: _Work) -> None:
    """Add the joint families' partials to the chunk's columns: each joint's column (a basis row of ``flat``) times
    its factors ``factors`` (K', n); written straight into a run of otherwise empty columns (``part.span``)."""
    f = factors[:, None, :]
    for out, src in ((w.G, part.pos), (w.A, part.ang)):
        if out is None:
            continue
        if part.span is not None:
            dst = out[part.span]
            np.take(flat, np.maximum(src, 0), axis=0, out=dst, mode="clip")
            dst *= f
        else:
            dst = np.take(flat, np.maximum(src, 0), axis=0) * f
        if src.min() < 0:
            dst[src < 0] = 0.0
        if part.span is None and len(set(part.at.tolist())) == len(part.at):
            out[part.at] += dst
        elif part.span is None:
            np.add.at(out, part.at, dst)  # repeated parameters add up


def chunk_columns(
    t: Terms, w: _Work, factors: NDArray[np.float64] | None, T: NDArray[np.float64], J: NDArray[np.float64]
) -> None:
    """The chunk's tool frames ``T`` (n, 4, 4) and parameter Jacobian ``J`` (n, rows, k) from its frames in ``w``
    (:func:`chunk_frames` with ``starts``) and the joint families' factors of these poses (K', n: ``part.which``)."""
    _basis(w)
    flat = w.B.reshape(-1, 3, w.B.shape[-1])
    _gathered(flat, t.first, t.first_coef, t.more, w.G, w.two[0])
    if w.A is not None:
        assert t.ang_first is not None
        _gathered(flat, t.ang_first, t.ang_coef, t.ang_more, w.A, w.two[0])
    if t.part is not None and factors is not None:
        _add_partials(t.part, flat, factors, w)
    T[:, :3] = w.F.transpose(2, 1, 0)
    T[:, 3] = (0.0, 0.0, 0.0, 1.0)
    J[:, :3] = w.G.transpose(2, 1, 0)
    if w.A is not None:
        J[:, 3:] = w.A.transpose(2, 1, 0)


def many_poses(
    plan: Plan,
    q_rows: NDArray[np.float64],
    params: NDArray[np.float64],
    moved: Moved | None,
    cols: NDArray[np.int64],
    motions: NDArray[np.int64],
    rows: int,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Tool frames (N, 4, 4) and the parameter Jacobian's columns ``cols`` (N, rows, k) of the rows' joint values
    ``q_rows`` (N, rows), in chunks of :data:`POSE_CHUNK` poses (``motions``: :func:`~robotcal.kinematics._segments.picked`)."""
    k = constants(plan, params)
    t = terms(plan, k, cols, motions, moved, rows)
    N = q_rows.shape[0]
    T, J = np.empty((N, 4, 4)), np.empty((N, rows, len(cols)))
    factors = None if moved is None or t.part is None else np.ascontiguousarray(moved[2][:, t.part.which].T)
    for s in range(0, N, POSE_CHUNK):
        e = min(N, s + POSE_CHUNK)
        w = _taken(plan, e - s, len(cols), rows)
        v = q_rows[s:e].T + k.offsets[:, None]
        chunk_frames(plan, k, v, w, True)
        chunk_columns(t, w, None if factors is None else factors[:, s:e], T[s:e], J[s:e])
        _given_back(plan, w)
    return T, J


def many_frames(plan: Plan, q_rows: NDArray[np.float64], params: NDArray[np.float64]) -> NDArray[np.float64]:
    """Tool frames (N, 4, 4) of the rows' joint values ``q_rows`` (N, rows), in chunks of :data:`POSE_CHUNK`."""
    k = constants(plan, params)
    N = q_rows.shape[0]
    T = np.empty((N, 4, 4))
    T[:, 3] = (0.0, 0.0, 0.0, 1.0)
    for s in range(0, N, POSE_CHUNK):
        e = min(N, s + POSE_CHUNK)
        w = _taken(plan, e - s, 0, 0)
        chunk_frames(plan, k, q_rows[s:e].T + k.offsets[:, None], w, False)
        T[s:e, :3] = w.F.transpose(2, 1, 0)
        _given_back(plan, w)
    return T

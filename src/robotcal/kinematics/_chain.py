r"""Batched forward kinematics and analytic Jacobians of a serial chain.

A chain is compiled into a list of *elementary motions*, each a rotation about or a translation
along one axis of the current frame, whose value is a kinematic parameter (plus the joint value
for the joint's own motion). One joint row is

* modified DH (Craig, the paper's Eq. 4):
  :math:`{}^{i-1}T_i = R_x(\alpha_{i-1})\,T_x(a_{i-1})\,R_z(\theta_i)\,T_z(d_i)`;
* standard DH: :math:`{}^{i-1}T_i = R_z(\theta_i)\,T_z(d_i)\,T_x(a_i)\,R_x(\alpha_i)`;
* a Hayati row (parallel axes) adds :math:`R_y(\beta)` after the x motions (see :mod:`robotcal.model._robot`);
* a URDF-style row: its origin, the origin's corrections, then the joint's motion about/along its axis;

and the chain is ``base @ base-correction @ rows... @ tool @ tool-correction``. The motions, and
everything else that moves with the parameters, come from the vector's **parameter families**
(:mod:`robotcal.model._families`): the rows' motions, the tool frame's corrections, the device
frame's (``base_*``, when the parameter vector is a space with the set-up's ``frame`` block),
the encoder gains and mimic multipliers acting on the joint values, the markers' offsets acting
on the measured point, and any family a user adds. :func:`compile_chain` compiles each family
against the vector (a :class:`Term`: the family and the positions of its parameters), once per
model (it is kept with the model, :meth:`~robotcal.model._robot.RobotModel.derived`), and the
evaluation sums their contributions; no parameter is found by its name.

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
returns results without the leading N axis. Every function takes a :class:`RobotModel` or a
compiled :class:`Chain`; the chain has the same functions as methods.

The columns of ``q`` are encoder readings. The joint families map them to joint values,
``q * scale + offset`` (the gains: joint i's value is ``(1 + gain_i) q_i``, plus the row's offset),
and give ``d value / d parameter`` (a gain's is ``q_i``): a parameter's Jacobian column is that
factor times the joint's own column (and a mimic follower adds ``multiplier`` times its column to
its leader's). The joint Jacobian is taken with respect to the readings (the joint's column
times ``d value / d reading``: ``1 + gain_i``, plus the rate of an offset).

Per-pose covariates (``covariates=``, a mapping of names such as ``temperature`` (K) and ``time``
(s) to arrays (N,)) reach the families that ask for them (:meth:`Family.covariates`): a family
that shifts a parameter (:meth:`Family.shifts`) makes the value its motion applies at pose n
``phi_target + sum_k factors[n, k] phi_k``, whose column in the Jacobian is the motion's column
times the factor. ``covariates=None`` evaluates those families at their reference (no shift); a
mapping that lacks a covariate a family asks for is a :class:`~robotcal.core.DataError` naming
both. A chain without such a family ignores ``covariates=`` and gives the same bytes either way.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robotcal.core import DataError, ParameterError
from robotcal.kinematics._poses import many_frames, many_poses
from robotcal.kinematics._segments import SMALL, Plan, assembled, columns, make_plan, picked, segment_frames
from robotcal.kinematics._shifts import Covariates, shift_positions, shifts
from robotcal.kinematics._walk import _Joints, _Motion, _walk, _walk_jacobians
from robotcal.model import FIXED, Family, Joint, Motion, RobotModel
from robotcal.params import ROBOT_BLOCK, ParameterSpace


@dataclass(frozen=True, eq=False, kw_only=True)
class Term:
    """A parameter family compiled against a parameter vector.

    Attributes
    ----------
    family : Family
    index : ndarray of int, shape (k,)
        Positions of the family's parameters in the vector.
    row_scale : ndarray of int, shape (rows,), or None
        Per row: position in the vector of the parameter multiplying its joint value, or -1.
    point_offsets : ndarray of int, shape (M,), or None
        Per measured point: position in the vector of its offset's x (then y, z), or -1.
    joint : bool
        Whether the family maps the readings to joint values (:meth:`Family.joint_map`).
    shifted : ndarray of int, shape (k,), or None
        Per parameter of the family: the position in the vector of the parameter whose value it
        shifts per pose (:meth:`Family.shifts`); None when it shifts none.
    """

    family: Family
    index: NDArray[np.int64]
    row_scale: NDArray[np.int64] | None = None
    point_offsets: NDArray[np.int64] | None = None
    joint: bool = False
    shifted: NDArray[np.int64] | None = None


def _term(model: RobotModel, f: Family, idx: NDArray[np.int64]) -> Term:
    """The family ``f`` of ``model`` whose parameters sit at ``idx`` of the vector."""

    def placed(local: NDArray[np.int64] | None) -> NDArray[np.int64] | None:
        return None if local is None else np.where(local >= 0, idx[np.maximum(local, 0)] if len(idx) else -1, -1)

    joint = any(getattr(type(f), m) is not getattr(Family, m) for m in ("joint_map", "joint_partials", "joint_rate"))
    f = f.bind(model)  # a family needing the model at evaluation (compliance: its masses) holds it
    return Term(
        family=f,
        index=idx,
        row_scale=placed(f.row_scale(model)),
        point_offsets=placed(f.point_offsets(model)),
        joint=joint,
    )


@dataclass(frozen=True, eq=False, kw_only=True)
class Chain:
    """A robot compiled for batched kinematics: its elementary motions, addressing a parameter vector.

    Made by :func:`compile_chain`; immutable. The kinematics functions of this module take a
    chain wherever they take a model, and the chain has them as methods
    (``chain.forward_kinematics(q, params)``); results are the same, bit for bit.

    Attributes
    ----------
    name : str
        The model's name, for messages.
    motions : tuple
        Elementary motions from the world frame to the tool frame (base, rows, tool), each
        addressing a parameter of the family that made it.
    link_ends : tuple of int, shape (rows,)
        Index of the motion completing link frame i.
    n_params : int
        Length P of the parameter vector.
    n_joints : int
        Independent joints n: the columns of ``q``.
    source : ndarray of int, shape (rows,)
        Per row: the column of ``q`` it takes its value from.
    parameter_names : tuple of str, shape (P,)
        Names of the parameter vector the motions address.
    nominal : ndarray, shape (P,)
        Nominal parameter vector (read-only), SI; the default ``params``.
    markers : ndarray, shape (M, 3)
        Nominal point of every marker in the tool frame, m; row 0 (the tool origin) is zero.
    terms : tuple of Term
        Every parameter family of the vector with the positions of its parameters: the robot's
        (``model.layout``) and the space's set-up blocks that have one (``Block.family``). Their
        joint-value, row-multiplier and measured-point contributions are summed at evaluation.
    """

    name: str
    motions: tuple[_Motion, ...]
    link_ends: tuple[int, ...]
    n_params: int
    n_joints: int
    source: NDArray[np.int64]
    parameter_names: tuple[str, ...]
    nominal: NDArray[np.float64]
    markers: NDArray[np.float64]
    terms: tuple[Term, ...]

    def __post_init__(self) -> None:
        row_param = np.full(len(self.link_ends), -1, dtype=np.int64)  # per row: the parameter scaling its value
        point_param = np.full(len(self.markers), -1, dtype=np.int64)  # per marker: its offset's x
        for t in self.terms:
            for out, placed in ((row_param, t.row_scale), (point_param, t.point_offsets)):
                if placed is not None:
                    out[placed >= 0] = placed[placed >= 0]
        object.__setattr__(self, "row_param", row_param)
        object.__setattr__(self, "point_param", point_param)
        object.__setattr__(self, "joint_terms", tuple(t for t in self.terms if t.joint))
        object.__setattr__(self, "shift_terms", tuple(t for t in self.terms if t.shifted is not None))
        object.__setattr__(self, "has_mimic", bool(np.any(row_param >= 0)))
        object.__setattr__(self, "plan", make_plan(self))

    @property
    def n_markers(self) -> int:
        """Measured points on the tool: 1 plus the extra markers."""
        return len(self.markers)

    def __repr__(self) -> str:
        return f"Chain({self.name!r}, rows={len(self.link_ends)}, n_joints={self.n_joints}, n_params={self.n_params})"

    row_param: NDArray[np.int64] = field(init=False, repr=False)
    """Per row (rows,): the position of the parameter multiplying its joint value (a mimic multiplier), or -1."""
    point_param: NDArray[np.int64] = field(init=False, repr=False)
    """Per marker (M,): the position of its offset's x (then y, z), or -1."""
    joint_terms: tuple[Term, ...] = field(init=False, repr=False)
    """The terms that map readings to joint values."""
    shift_terms: tuple[Term, ...] = field(init=False, repr=False)
    """The terms that shift parameter values per pose, from the covariates."""
    has_mimic: bool = field(init=False, repr=False)
    """True when some row's value is scaled (a mimic follower: else q's columns are the rows' values)."""
    plan: Plan | None = field(init=False, repr=False)
    """The chain by segments (:mod:`robotcal.kinematics._segments`), or None where the motion-by-motion walk is used."""

    @property
    def parameters(self) -> NDArray[np.float64]:
        """A copy of the nominal parameter vector, shape (P,)."""
        return self.nominal.copy()

    def forward_kinematics(
        self, q: ArrayLike, params: ArrayLike | None = None, *, covariates: Covariates = None
    ) -> NDArray[np.float64]:
        """Tool frames (N, 4, 4): :func:`forward_kinematics` of this chain."""
        return forward_kinematics(self, q, params, covariates=covariates)

    def link_frames(
        self, q: ArrayLike, params: ArrayLike | None = None, *, covariates: Covariates = None
    ) -> NDArray[np.float64]:
        """Link frames (N, rows, 4, 4): :func:`link_frames` of this chain."""
        return link_frames(self, q, params, covariates=covariates)

    def parameter_jacobian(
        self,
        q: ArrayLike,
        params: ArrayLike | None = None,
        *,
        covariates: Covariates = None,
        columns: ArrayLike | None = None,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Tool frames and parameter Jacobian (N, 6, P or k): :func:`parameter_jacobian` of this chain."""
        return parameter_jacobian(self, q, params, covariates=covariates, columns=columns)

    def joint_jacobian(
        self, q: ArrayLike, params: ArrayLike | None = None, *, covariates: Covariates = None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Tool frames and joint Jacobian (N, 6, n): :func:`joint_jacobian` of this chain."""
        return joint_jacobian(self, q, params, covariates=covariates)

    def joint_values(self, q: ArrayLike, params: ArrayLike | None = None) -> NDArray[np.float64]:
        """Every row's joint value (N, rows): :func:`joint_values` of this chain."""
        return joint_values(self, q, params)


def _compiled(m: Motion, k: int, idx: NDArray[np.int64], joint: int) -> _Motion:
    """One elementary motion addressing the family's parameter ``k`` (at ``idx[k]``) and joint ``joint``."""
    if k < 0:
        return _Motion(m.kind, fixed=m.fixed)
    return _Motion(m.kind, int(idx[k]), joint if m.joint else -1)


def _compile(
    model: RobotModel,
    names: tuple[str, ...] | None = None,
    nominal: NDArray[np.float64] | None = None,
    setup: tuple[Term, ...] = (),
) -> Chain:
    """The chain of ``model`` over the parameter vector ``names`` (default the model's own, with its
    nominal values; no memo: :func:`compile_chain` keeps it).

    Its families are the model's (``model.layout``) and the set-up's ``setup`` terms (the device
    frame's corrections and the markers' offsets of a space's blocks); each gives its motions
    after the base, in each row and after the tool.
    """
    names = model.parameter_names if names is None else names
    nominal = model.parameters if nominal is None else nominal
    terms = tuple(_term(model, f, idx) for f, idx in model.layout.members) + setup

    def stage(where: str | int, joint: int) -> list[_Motion]:
        return [_compiled(m, k, t.index, joint) for t in terms for m, k in t.family.motions(model, where)]

    motions: list[_Motion] = [_Motion(FIXED, fixed=np.array(model.base)), *stage("base", -1)]
    link_ends = []
    for i in range(len(model.joints)):
        motions += stage(i, i)
        link_ends.append(len(motions) - 1)
    motions += [_Motion(FIXED, fixed=np.array(model.tool)), *stage("tool", -1)]
    markers = np.vstack([np.zeros((1, 3)), np.array(model.markers, dtype=float).reshape(-1, 3)])
    applied = {m.param for m in motions if m.param >= 0}
    terms = tuple(replace(t, shifted=shift_positions(model, t.family, len(t.index), applied, names)) for t in terms)
    nominal = np.array(nominal, dtype=float)
    for a in (nominal, markers):
        a.setflags(write=False)
    return Chain(
        name=model.name, motions=tuple(motions), link_ends=tuple(link_ends), n_params=len(names),
        n_joints=model.n_joints, source=np.array(model.row_sources, dtype=np.int64), parameter_names=names,
        nominal=nominal, markers=markers, terms=terms,
    )  # fmt: skip


def _setup_terms(model: RobotModel, space: ParameterSpace) -> tuple[Term, ...]:
    """The terms of the space's set-up blocks that have a family (``frame``, ``markers``)."""
    out, start = [], 0
    for b in space.blocks:
        if b.family is not None and b.name != ROBOT_BLOCK:
            out.append(_term(model, b.family, np.arange(start, start + len(b), dtype=np.int64)))
        start += len(b)
    return tuple(out)


def compile_chain(model: RobotModel, space: ParameterSpace | None = None) -> Chain:
    """The compiled kinematic chain of ``model``, built once per model (and space) and then reused.

    Parameters
    ----------
    model : RobotModel
    space : ParameterSpace, optional
        Which parameter vector the chain's motions address. None means the model's own vector,
        ``model.parameter_names`` (P,), SI units: the base is the description's, markers sit
        at their nominal points. A :class:`~robotcal.params.ParameterSpace` whose first block
        is the model's (``ParameterSpace.from_model(model)``, then nuisance blocks) gives a
        chain over the space's whole vector (S,): the robot's parameters keep their places,
        its ``frame`` block corrects the base and its ``markers`` block the markers, and the
        other nuisance parameters (a plane, a bar length) move no motion, so their Jacobian
        columns are zero.

    Returns
    -------
    Chain
        Immutable, and kept with the model
        (:meth:`~robotcal.model._robot.RobotModel.derived`, one per layout of the vector), so the
        kinematics functions compile a model once, however often they are called, and no cache
        outlives the model.

    Raises
    ------
    ParameterError
        If ``space`` does not start with ``model``'s parameters.
    """
    if space is None:
        return model.derived("kinematics.chain", lambda: _compile(model))
    if not isinstance(space, ParameterSpace):
        raise ParameterError(f"space= must be a ParameterSpace or None, got {type(space).__name__}")
    first = space.blocks[0] if space.blocks else None
    if first is None or first.name != ROBOT_BLOCK or tuple(first.names) != model.parameter_names:
        raise ParameterError(
            f"space= must start with the parameters of model {model.name!r} (its block {ROBOT_BLOCK!r}); "
            "build it with ParameterSpace.from_model(model).with_blocks(...)"
        )
    names = tuple(space.names)
    # the motions depend on which set-up blocks the space has; the nuisance values on nothing here
    key = "kinematics.chain:" + "|".join(b.name for b in space.blocks) + f":{len(names)}"
    chain = model.derived(key, lambda: _compile(model, names, space.nominal, _setup_terms(model, space)))
    if chain.parameter_names != names or not np.array_equal(chain.nominal, space.nominal):
        return _compile(model, names, space.nominal, _setup_terms(model, space))
    return chain


def _chain_of(model: RobotModel | Chain) -> Chain:
    return model if isinstance(model, Chain) else compile_chain(model)


def _row_gains(chain: Chain, params: NDArray[np.float64]) -> NDArray[np.float64]:
    """Per row: 1, or the mimic multiplier of a follower, shape (rows,)."""
    return np.where(chain.row_param >= 0, params[np.maximum(chain.row_param, 0)], 1.0)


def _joint_values(chain: Chain, q: NDArray[np.float64], params: NDArray[np.float64], partials: bool) -> _Joints:
    """The corrected joint values of readings ``q`` (N, n): each joint family's scale and offset."""
    scale: NDArray[np.float64] | None = None
    offset: NDArray[np.float64] | None = None
    rate: NDArray[np.float64] | None = None
    coupled: NDArray[np.float64] | None = None
    moved: list[tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]] = []
    for t in chain.joint_terms:
        phi = params[t.index]
        s, o = t.family.joint_map(q, phi)
        r = t.family.joint_rate(q, phi) if o is not None else None
        if r is not None and r.ndim == 3:  # d offset_i / d q_j: an offset coupling the joints
            coupled, r = (r if coupled is None else coupled + r), None
        scale = s if scale is None else scale if s is None else scale * s
        offset = o if offset is None else offset if o is None else offset + o
        rate = r if rate is None else rate if r is None else rate + r
        got = t.family.joint_partials(q, phi) if partials else None
        if got is not None:
            own = np.asarray(got[2], dtype=np.int64) if len(got) > 2 else np.arange(len(got[0]))
            moved.append((np.asarray(got[0], dtype=np.int64), t.index[own], np.asarray(got[1], dtype=float)))
    value = q if scale is None else q * scale
    if offset is not None:
        value = value + offset
    rate = scale if rate is None else (1.0 if scale is None else scale) + rate
    if coupled is not None:  # the whole d value / d reading; the Jacobians multiply by it
        diag = np.arange(q.shape[1])
        coupled = coupled.copy()
        coupled[:, diag, diag] += np.broadcast_to(1.0 if rate is None else rate, q.shape)
        rate = None
    together = (
        (moved[0] if len(moved) == 1 else tuple(np.concatenate([m[i] for m in moved], axis=i // 2) for i in range(3)))
        if moved
        else None
    )
    return _Joints(value=value, rate=rate, moved=together, coupled=coupled)  # type: ignore[arg-type]


def joint_values(model: RobotModel | Chain, q: ArrayLike, params: ArrayLike | None = None) -> NDArray[np.float64]:
    """The value of every joint of the chain, mimic followers included.

    Parameters
    ----------
    model : RobotModel or Chain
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
    chain = _chain_of(model)
    qa, single = _check_q(chain, q)
    phi = _check_params(chain, params)
    full = _joint_values(chain, qa, phi, False).value[:, chain.source] * _row_gains(chain, phi)
    return full[0] if single else full


def row_at_zero(j: Joint) -> NDArray[np.float64]:
    """Transform (4, 4) of one joint row at joint value 0 (offsets included), in the parent frame."""
    return j.row.at_zero()


def _check_q(model: RobotModel | Chain, q: ArrayLike) -> tuple[NDArray[np.float64], bool]:
    arr = np.asarray(q, dtype=float)
    single = arr.ndim == 1
    if single:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != model.n_joints:
        raise DataError(f"joint array has shape {np.shape(q)}, expected (N, {model.n_joints}) for model {model.name!r}")
    if not np.isfinite(arr.sum()) and not np.all(np.isfinite(arr)):  # one reduction when all is well
        rows = np.flatnonzero(~np.all(np.isfinite(arr), axis=1))
        raise DataError(f"joint array has non-finite values in row(s) {rows[:10].tolist()}")
    return arr, single


def _check_params(model: RobotModel | Chain, params: ArrayLike | None) -> NDArray[np.float64]:
    if params is None:
        return model.parameters
    vec = np.asarray(params, dtype=float)
    P = len(model.parameter_names)
    if vec.shape != (P,):
        raise ParameterError(f"parameter vector has shape {vec.shape}, expected ({P},) for model {model.name!r}")
    if not np.isfinite(vec.sum()) and not np.all(np.isfinite(vec)):
        bad = [model.parameter_names[i] for i in np.flatnonzero(~np.isfinite(vec))]
        raise ParameterError(f"non-finite parameter values: {', '.join(bad)}")
    return vec


def _check_columns(model: RobotModel | Chain, columns: ArrayLike | None) -> tuple[NDArray[np.int64], NDArray] | None:
    """The parameter positions ``columns`` asked of a Jacobian, sorted and unique (k,), and where each asked
    column is among them (its inverse); None for every column."""
    if columns is None:
        return None
    cols = np.asarray(columns)
    P = len(model.parameter_names)
    if cols.ndim != 1 or (cols.size and not np.issubdtype(cols.dtype, np.integer)):
        raise ParameterError(
            f"columns= must be a 1-D array of parameter positions, got shape {cols.shape} {cols.dtype}"
        )
    cols = cols.astype(np.int64)
    if cols.size and (cols.min() < 0 or cols.max() >= P):
        raise ParameterError(f"columns= holds positions outside 0..{P - 1} of model {model.name!r}'s {P} parameters")
    if cols.size < 2 or bool(np.all(cols[1:] > cols[:-1])):  # sorted and unique already (a fit's)
        return cols, np.arange(cols.size)
    uniq, inv = np.unique(cols, return_inverse=True)
    return uniq, inv.ravel()


def _picked_columns(J: NDArray[np.float64] | None, sel: tuple[NDArray[np.int64], NDArray] | None) -> NDArray | None:
    """``J`` (N, rows, k) of the sorted unique columns in the order and repeats asked (:func:`_check_columns`)."""
    if J is None or sel is None or np.array_equal(sel[0], sel[0][sel[1]]):
        return J
    return np.ascontiguousarray(J[:, :, sel[1]])


def _evaluate(
    chain: Chain,
    q: NDArray[np.float64],
    params: NDArray[np.float64],
    *,
    param_jac: bool = False,
    joint_jac: bool = False,
    links: bool = False,
    covariates: Covariates = None,
    position_only: bool = False,
    cols: NDArray[np.int64] | None = None,
) -> tuple[NDArray[np.float64], NDArray | None, NDArray | None, NDArray | None]:
    """Tool frames (N, 4, 4), the parameter (N, 6, P) and joint (N, 6, n) Jacobians when asked (3 rows with
    ``position_only``; only the parameter columns ``cols``, sorted and unique, (N, rows, k)), and the link
    frames (N, rows, 4, 4) with ``links``: by segments where the chain has a plan
    (:mod:`robotcal.kinematics._segments`), else motion by motion."""
    joints = _joint_values(chain, q, params, param_jac)
    plan = None if chain.shift_terms or joints.coupled is not None else chain.plan  # plain chains only
    if plan is not None and not (links or joint_jac) and len(q) > (CHUNK_POSES if param_jac else SMALL):
        return _in_chunks(chain, plan, joints, params, param_jac, position_only, cols)
    if plan is not None and not plan.direct:
        plan = None  # a mimic follower: the walk
    if plan is not None and not links and (len(q) <= SEGMENT_POSES or not (param_jac or joint_jac)):
        return _by_segments(plan, joints, params, param_jac, joint_jac, position_only, cols) + (None,)
    gains = _row_gains(chain, params)
    q_rows = joints.value[:, chain.source] * gains if chain.has_mimic else joints.value  # one column per row
    N = q_rows.shape[0]
    shift = shifts(chain.shift_terms, chain.name, params, covariates, N)
    R, p, axes, link_R, link_p = _walk(chain, q_rows, params, param_jac or joint_jac, links, shift)

    T = np.zeros((N, 4, 4))
    T[:, :3, :3] = R
    T[:, :3, 3] = p
    T[:, 3, 3] = 1.0
    Jp, Jq = _walk_jacobians(chain, plan, axes, p, joints, gains, shift, param_jac, joint_jac, position_only, cols)
    L = None
    if links:
        L = np.zeros((N, len(chain.link_ends), 4, 4))
        L[:, :, :3, :3] = np.stack(link_R, axis=1)
        L[:, :, :3, 3] = np.stack(link_p, axis=1)
        L[:, :, 3, 3] = 1.0
    return T, Jp, Jq, L


def _by_segments(
    plan: Plan,
    joints: _Joints,
    params: NDArray[np.float64],
    param_jac: bool,
    joint_jac: bool,
    position_only: bool,
    cols: NDArray[np.int64] | None = None,
) -> tuple[NDArray[np.float64], NDArray | None, NDArray | None]:
    """:func:`_evaluate` by the chain's segments: tool frames and the Jacobians asked for (3 or 6 rows; the
    parameter columns ``cols`` only, computed from the motions that reach them)."""
    F, E, k = segment_frames(plan, joints.value, params, param_jac or joint_jac)
    T = np.array(F)
    T[:, 3] = (0.0, 0.0, 0.0, 1.0)
    if E is None:
        return T, None, None
    motions = None if cols is None else picked(plan, cols, joints.moved if param_jac else None, joint_jac)
    G = columns(plan, T, E, k, 3 if position_only else 6, motions)
    return (T, *assembled(plan, G, joints.moved, joints.rate, param_jac, joint_jac, cols, motions))


def _in_chunks(
    chain: Chain,
    plan: Plan,
    joints: _Joints,
    params: NDArray[np.float64],
    param_jac: bool,
    position_only: bool,
    cols: NDArray[np.int64] | None,
) -> tuple[NDArray[np.float64], NDArray | None, None, None]:
    """:func:`_evaluate` of many poses in chunks laid out pose-minor (:mod:`robotcal.kinematics._poses`): the tool
    frames (N, 4, 4) and, with ``param_jac``, the parameter Jacobian (N, 3 or 6, P or k)."""
    q_rows, moved = (joints.value, joints.moved) if plan.direct else _per_row(chain, joints, params, param_jac)
    if not param_jac:
        return many_frames(plan, q_rows, params), None, None, None
    asked = np.arange(chain.n_params) if cols is None else cols
    motions = picked(plan, asked, moved, False)
    return many_poses(plan, q_rows, params, moved, asked, motions, 3 if position_only else 6) + (None, None)


def _per_row(
    chain: Chain, joints: _Joints, params: NDArray[np.float64], partials: bool
) -> tuple[NDArray[np.float64], tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]] | None]:
    """Every row's value (N, rows), mimic followers' ``multiplier * leader``, and the joint families' partials per
    row (rows (K,), parameter positions (K,), factors (N, K)): the families' of the row's column of q (times a
    follower's multiplier), and each follower's multiplier (its factor the leader's value)."""
    gains = _row_gains(chain, params)
    q_rows = joints.value[:, chain.source] * gains
    if not partials:
        return q_rows, None
    rows, pars, facs = [], [], []
    if joints.moved is not None:
        c, i, f = joints.moved
        for r, src in enumerate(chain.source.tolist()):
            hit = np.flatnonzero(c == src)
            rows.append(np.full(len(hit), r, dtype=np.int64))
            pars.append(i[hit])
            facs.append(f[:, hit] * gains[r])
    follow = np.flatnonzero(chain.row_param >= 0)
    rows.append(follow)
    pars.append(chain.row_param[follow])
    facs.append(joints.value[:, chain.source[follow]])
    return q_rows, (np.concatenate(rows), np.concatenate(pars), np.concatenate(facs, axis=1))


SEGMENT_POSES = 200
"""Joint Jacobians of up to this many poses are taken by segments (:mod:`robotcal.kinematics._segments`), more by
the motion-by-motion walk: its numpy calls are then on long arrays and cost no more, while the segments'
columns of all motions at once outgrow the small-block memory (fresh memory from the system costs more
than the arithmetic on it). Forward kinematics alone is taken by segments at any size (above
:data:`~robotcal.kinematics._segments.SMALL` poses in chunks, :func:`~robotcal.kinematics._poses.many_frames`)."""

CHUNK_POSES = 16
"""Parameter Jacobians of more than this many poses are taken in chunks laid out pose-minor
(:func:`~robotcal.kinematics._poses.many_poses`): from about 20 poses on they cost less than the segments'
columns of all motions at once (on the iiwa 7, 2.9 against 4.8 us a pose at 100 poses, 2.0 against 3.9 at 200)."""


def forward_kinematics(
    model: RobotModel | Chain, q: ArrayLike, params: ArrayLike | None = None, *, covariates: Covariates = None
) -> NDArray[np.float64]:
    """Tool (end-effector) frames in the world frame.

    Parameters
    ----------
    model : RobotModel or Chain
        The chain (a model is compiled once, :func:`compile_chain`).
    q : array_like, shape (N, n) or (n,)
        Joint values, rad (revolute) or m (prismatic).
    params : array_like, shape (P,), optional
        Full kinematic parameter vector (see :mod:`robotcal.model._robot`); default the model's nominal.
    covariates : mapping of str to array_like (N,), optional
        Per-pose covariates (``temperature`` K, ``time`` s) for the families that ask for them;
        None: those families at their reference (see the module docstring).

    Returns
    -------
    ndarray, shape (N, 4, 4) or (4, 4)
        Homogeneous transforms; translations in m.
    """
    chain = _chain_of(model)
    qa, single = _check_q(chain, q)
    T = _evaluate(chain, qa, _check_params(chain, params), covariates=covariates)[0]
    return T[0] if single else T


def link_frames(
    model: RobotModel | Chain, q: ArrayLike, params: ArrayLike | None = None, *, covariates: Covariates = None
) -> NDArray[np.float64]:
    """World frames of every link (DH frame i after joint i, mimic followers included); ``covariates`` as
    for :func:`forward_kinematics`.

    Returns
    -------
    ndarray, shape (N, len(model.joints), 4, 4) or (len(model.joints), 4, 4)
    """
    chain = _chain_of(model)
    qa, single = _check_q(chain, q)
    L = _evaluate(chain, qa, _check_params(chain, params), links=True, covariates=covariates)[3]
    assert L is not None
    return L[0] if single else L


def parameter_jacobian(
    model: RobotModel | Chain,
    q: ArrayLike,
    params: ArrayLike | None = None,
    *,
    covariates: Covariates = None,
    columns: ArrayLike | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Tool frames and the Jacobian of the tool pose with respect to every kinematic parameter.

    Parameters
    ----------
    model : RobotModel or Chain
    q : array_like, shape (N, n) or (n,)
        Joint values, rad or m.
    params : array_like, shape (P,), optional
        Parameter vector at which to linearise; default nominal.
    covariates : mapping of str to array_like (N,), optional
        Per-pose covariates, as for :func:`forward_kinematics`.
    columns : array_like of int, shape (k,), optional
        Positions in the parameter vector of the columns wanted (any order, repeats allowed); only those are
        computed (the motions that reach no asked parameter are skipped). Default: all P columns.

    Returns
    -------
    T : ndarray, shape (N, 4, 4)
        Tool frames.
    J : ndarray, shape (N, 6, P), or (N, 6, k) with ``columns`` (``J_full[:, :, columns]``)
        Rows 0-2: derivative of the tool position (m per m, or m per rad); rows 3-5: angular
        rate of the tool frame in world coordinates (rad per unit), so that
        ``dR = skew(J[:, 3:] @ dphi) @ R``. Columns follow ``model.parameter_names``.
    """
    chain = _chain_of(model)
    qa, single = _check_q(chain, q)
    phi, sel = _check_params(chain, params), _check_columns(chain, columns)
    T, J, _, _ = _evaluate(chain, qa, phi, param_jac=True, covariates=covariates, cols=None if sel is None else sel[0])
    J = _picked_columns(J, sel)
    assert J is not None
    return (T[0], J[0]) if single else (T, J)


def position_jacobian(
    model: RobotModel | Chain,
    q: ArrayLike,
    params: ArrayLike | None = None,
    *,
    covariates: Covariates = None,
    columns: ArrayLike | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Tool points and the Jacobian of the tool position only: the rows a fit of measured points uses.

    Parameters
    ----------
    model : RobotModel or Chain
    q : array_like, shape (N, n) or (n,)
        Joint values, rad or m.
    params : array_like, shape (P,), optional
        Parameter vector at which to linearise; default nominal.
    covariates : mapping of str to array_like (N,), optional
        As for :func:`forward_kinematics`.
    columns : array_like of int, shape (k,), optional
        The parameter columns wanted, as for :func:`parameter_jacobian`; default all P.

    Returns
    -------
    points : ndarray, shape (N, 3)
        Tool positions, m.
    J : ndarray, shape (N, 3, P) or (N, 3, k)
        Rows 0-2 of :func:`parameter_jacobian` (m per m, or m per rad), computed without the angular rows.
    """
    chain = _chain_of(model)
    qa, single = _check_q(chain, q)
    phi, sel = _check_params(chain, params), _check_columns(chain, columns)
    cols = None if sel is None else sel[0]
    T, J, _, _ = _evaluate(chain, qa, phi, param_jac=True, position_only=True, covariates=covariates, cols=cols)
    J = _picked_columns(J, sel)
    assert J is not None
    return (T[0, :3, 3], J[0]) if single else (T[:, :3, 3], J)


def joint_jacobian(
    model: RobotModel | Chain, q: ArrayLike, params: ArrayLike | None = None, *, covariates: Covariates = None
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Tool frames and the geometric Jacobian with respect to the joint values (``covariates`` as for
    :func:`forward_kinematics`).

    Returns
    -------
    T : ndarray, shape (N, 4, 4)
    J : ndarray, shape (N, 6, n)
        Linear (rows 0-2, m per rad or m per m) and angular (rows 3-5, world frame) parts.
    """
    chain = _chain_of(model)
    qa, single = _check_q(chain, q)
    T, _, J, _ = _evaluate(chain, qa, _check_params(chain, params), joint_jac=True, covariates=covariates)
    assert J is not None
    return (T[0], J[0]) if single else (T, J)

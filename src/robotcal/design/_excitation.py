r"""Excitation trajectories for dynamic identification: finite Fourier series per joint (Swevers et al., 1997).

Joint i follows, with base pulsation :math:`\omega_f = 2 \pi f` and H harmonics,

.. math::

    q_i(t) = q_{0,i} + \sum_{l=1}^{H} \frac{a_{il}}{\omega_f l} \sin(\omega_f l t)
             - \frac{b_{il}}{\omega_f l} \cos(\omega_f l t),

so :math:`\dot q_i = \sum_l a_{il} \cos(\omega_f l t) + b_{il} \sin(\omega_f l t)` and
:math:`\ddot q_i = \omega_f \sum_l l (b_{il} \cos(\omega_f l t) - a_{il} \sin(\omega_f l t))`, in closed form.
The trajectory is periodic with period 1/f; with :math:`\sum_l a_{il} = 0` and :math:`\sum_l l\, b_{il} = 0`
it starts and ends each period at rest (zero velocity and acceleration), which the optimiser keeps.

Limits. Position, velocity and acceleration limits are checked on a dense grid of
:data:`GRID_PER_HARMONIC` samples per period of the highest harmonic, with the excess between grid
points bounded: a trigonometric polynomial d of degree H (pulsation :math:`H\omega_f`) has
:math:`|\ddot d| \le (H\omega_f)^2 \|d\|_\infty` (Bernstein's inequality), and a maximum lies within half a
grid step h of a grid point, so the true maximum exceeds the grid's by at most
:math:`\kappa \|d\|_\infty` with :math:`\kappa = (H\omega_f h)^2 / 8`. That margin is added to every
grid maximum, so a trajectory accepted here respects its limits at *every* time, not only at the samples.
A trajectory is made feasible by scaling each joint's coefficients (its motion about the offset),
which scales its deviation, velocity and acceleration alike: :func:`fit_to_limits`.

Optimisation. :func:`optimise_excitation` minimises the log of the condition number (or maximises the
log-determinant) of a regressor given as a callable ``regressor(q, qd, qdd) -> (N*n, P)`` over the
coefficients, under the rest constraints, each candidate fitted to the limits; the columns kept are the
independent ones of a pivoted QR of the regressor on random states within the limits (the base columns).
The condition number is not smooth where its smallest singular values coincide, which is where a design
ends (several joints' friction columns at the same level), and Powell's method stalls there; so the search
first minimises a smooth upper bound of it, :math:`\frac1p \log \sum_i \sigma_i^p + \frac1p \log \sum_i
\sigma_i^{-p}` (a log-sum-exp of the log singular values, within :math:`2 \log(P) / p` of the log condition
number), for half the evaluations, then the condition number itself from there.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robotcal.core import DataError, blas_threads
from robotcal.model import RobotModel

GRID_PER_HARMONIC = 64
"""Samples of the limit-check grid per period of the highest harmonic."""

EXCITATION_CRITERIA = ("cond", "logdet")
"""What :func:`optimise_excitation` optimises: the regressor's condition number, or minus its log-determinant."""

SMOOTHING = 20.0
"""Power p of the smooth bound of the condition number the search minimises first (see the module)."""

BASE_TOL = 1e-8
"""A regressor column is dependent when its pivoted-QR diagonal is below this times the largest."""

Regressor = Callable[[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]], NDArray[np.float64]]
"""``regressor(q, qd, qdd) -> Y``: q, qd, qdd of shape (N, n), SI; Y of shape (N*n, P)."""


def _array(value: ArrayLike, name: str, shape: tuple[int, ...]) -> NDArray[np.float64]:
    a = np.asarray(value, dtype=float)
    if a.shape != shape or not np.all(np.isfinite(a)):
        raise DataError(f"{name}= must be finite with shape {shape}, got shape {a.shape}")
    return a


@dataclass(frozen=True)
class FourierTrajectory:
    """A finite Fourier series per joint (see the module's formula).

    Attributes
    ----------
    base_frequency : float
        f, Hz; the trajectory's period is 1/f, s.
    a, b : ndarray, shape (n, H)
        Coefficients of harmonic l = 1..H, rad/s (m/s for a prismatic joint).
    offset : ndarray, shape (n,)
        q_0, rad or m: the mean position.
    """

    base_frequency: float
    a: NDArray[np.float64]
    b: NDArray[np.float64]
    offset: NDArray[np.float64]

    def __post_init__(self) -> None:
        f = float(self.base_frequency)
        if not (np.isfinite(f) and f > 0):
            raise DataError(f"base_frequency= must be a positive number of Hz, got {self.base_frequency!r}")
        a = np.atleast_2d(np.asarray(self.a, dtype=float))
        offset = _array(np.atleast_1d(self.offset), "offset", (a.shape[0],))
        object.__setattr__(self, "base_frequency", f)
        object.__setattr__(self, "a", _array(a, "a", a.shape))
        object.__setattr__(self, "b", _array(np.atleast_2d(self.b), "b", a.shape))
        object.__setattr__(self, "offset", offset)

    @property
    def n_joints(self) -> int:
        return int(self.a.shape[0])

    @property
    def harmonics(self) -> int:
        return int(self.a.shape[1])

    @property
    def period(self) -> float:
        """1/f, s."""
        return 1.0 / self.base_frequency

    def evaluate(self, t: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Positions, velocities and accelerations, each of shape (len(t), n), at times ``t`` (s), closed form."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        w = 2.0 * np.pi * self.base_frequency * np.arange(1, self.harmonics + 1)  # (H,)
        s, c = np.sin(t[:, None] * w), np.cos(t[:, None] * w)  # (N, H)
        q = self.offset + s @ (self.a / w).T - c @ (self.b / w).T
        qd = c @ self.a.T + s @ self.b.T
        qdd = c @ (self.b * w).T - s @ (self.a * w).T
        return q, qd, qdd

    def __call__(self, t: ArrayLike) -> NDArray[np.float64]:
        """Joint positions, shape (len(t), n), at times ``t`` (s)."""
        return self.evaluate(t)[0]

    def scaled(self, factor: ArrayLike) -> FourierTrajectory:
        """The trajectory with each joint's motion about its offset scaled by ``factor`` (n,) or a scalar."""
        k = np.broadcast_to(np.asarray(factor, dtype=float), (self.n_joints,))[:, None]
        return FourierTrajectory(self.base_frequency, self.a * k, self.b * k, self.offset)

    def to_dict(self) -> dict[str, Any]:
        return {
            "type": "fourier",
            "base_frequency_hz": self.base_frequency,
            "a": self.a.tolist(),
            "b": self.b.tolist(),
            "offset": self.offset.tolist(),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> FourierTrajectory:
        """The trajectory of :meth:`to_dict`'s output."""
        if not isinstance(d, dict) or d.get("type") != "fourier":
            raise DataError("a Fourier trajectory needs a mapping with type 'fourier'")
        try:
            return cls(d["base_frequency_hz"], d["a"], d["b"], d["offset"])
        except KeyError as e:
            raise DataError(f"a Fourier trajectory needs the key {e.args[0]!r}") from None


@dataclass(frozen=True)
class ExcitationLimits:
    """Joint limits an excitation respects: position range, speed and acceleration.

    Attributes
    ----------
    position : ndarray, shape (n, 2)
        Lower and upper position, rad or m.
    velocity, acceleration : ndarray, shape (n,)
        Largest |qd|, rad/s (m/s), and |qdd|, rad/s^2 (m/s^2).
    source : dict
        Where each came from (``"model"`` or ``"option"``), stated in results.
    """

    position: NDArray[np.float64]
    velocity: NDArray[np.float64]
    acceleration: NDArray[np.float64]
    source: dict[str, str]

    def to_dict(self) -> dict[str, Any]:
        return {
            "position": self.position.tolist(),
            "velocity": self.velocity.tolist(),
            "acceleration": self.acceleration.tolist(),
            "source": dict(self.source),
        }


def _per_joint(value: ArrayLike | None, name: str, n: int, model_value: Any) -> tuple[NDArray[np.float64], str]:
    if value is None:
        if model_value is None:
            raise DataError(f"{name}= is needed: the model has no {name} limits")
        return np.asarray(model_value, dtype=float), "model"
    v = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy() if np.size(value) in (1, n) else None
    if v is None or not np.all(np.isfinite(v)) or np.any(v <= 0):
        raise DataError(f"{name}= must be a positive limit, one or {n} values, got {value!r}")
    return v, "option"


def excitation_limits(
    model: RobotModel,
    *,
    velocity: ArrayLike | None = None,
    acceleration: ArrayLike | None = None,
    position: ArrayLike | None = None,
) -> ExcitationLimits:
    """The limits an excitation of ``model`` respects: the model's where it has them, else the options.

    Parameters
    ----------
    model : RobotModel
        Its joint limits are the position limits (an unlimited joint: 2 pi, or 2 m, about 0).
    velocity, acceleration : float or array_like, shape (n,), optional
        rad/s and rad/s^2 (m/s, m/s^2); needed, as robot descriptions here carry no speed limits.
    position : array_like, shape (n, 2), optional
        Overrides the model's position limits, rad or m.

    Raises
    ------
    DataError
        Naming the option missing or invalid.
    """
    n = model.n_joints
    pos, pos_src = model.sampling_limits.copy(), "model"
    if position is not None:
        pos, pos_src = _array(position, "position", (n, 2)), "option"
        if np.any(pos[:, 0] >= pos[:, 1]):
            raise DataError("position= limits need lower < upper on every joint")
    v, v_src = _per_joint(velocity, "velocity", n, None)
    acc, a_src = _per_joint(acceleration, "acceleration", n, None)
    return ExcitationLimits(pos, v, acc, {"position": pos_src, "velocity": v_src, "acceleration": a_src})


def _grid(traj: FourierTrajectory) -> tuple[NDArray[np.float64], float]:
    """The limit-check grid over one period and its margin factor kappa."""
    m = GRID_PER_HARMONIC * traj.harmonics
    h = traj.period / m
    kappa = (2.0 * np.pi * traj.base_frequency * traj.harmonics * h) ** 2 / 8.0
    return np.arange(m, dtype=float) * h, kappa


def _bounds(traj: FourierTrajectory) -> dict[str, NDArray[np.float64]]:
    """Guaranteed bounds over all time, per joint: deviation above and below the offset, |qd|, |qdd|."""
    t, kappa = _grid(traj)
    q, qd, qdd = traj.evaluate(t)
    dev = q - traj.offset
    pad = lambda x: kappa * np.abs(x).max(axis=0) / (1.0 - kappa)  # noqa: E731
    return {
        "above": dev.max(axis=0) + pad(dev),
        "below": -dev.min(axis=0) + pad(dev),
        "velocity": np.abs(qd).max(axis=0) + pad(qd),
        "acceleration": np.abs(qdd).max(axis=0) + pad(qdd),
    }


def limit_violations(traj: FourierTrajectory, limits: ExcitationLimits) -> list[str]:
    """The limits ``traj`` may exceed at some time (guaranteed bounds, see the module), as messages; [] if none."""
    b = _bounds(traj)
    lo, hi = limits.position[:, 0], limits.position[:, 1]
    out = []
    for i in range(traj.n_joints):
        checks = (
            ("upper position limit", traj.offset[i] + b["above"][i], hi[i], 1),
            ("lower position limit", traj.offset[i] - b["below"][i], lo[i], -1),
            ("velocity limit", b["velocity"][i], limits.velocity[i], 1),
            ("acceleration limit", b["acceleration"][i], limits.acceleration[i], 1),
        )
        for what, value, limit, sign in checks:
            if sign * (value - limit) > 1e-12 * max(1.0, abs(limit)):
                out.append(f"joint {i + 1}: may reach {value:.6g} beyond its {what} {limit:.6g}")
    return out


def fit_to_limits(traj: FourierTrajectory, limits: ExcitationLimits, *, fill: bool = False) -> FourierTrajectory:
    """``traj`` with each joint's motion scaled down (or, with ``fill``, up) to meet its tightest limit.

    The offset must lie inside the position limits. Scaling the coefficients of joint i by s scales
    its deviation, velocity and acceleration by s, so the largest s meeting every guaranteed bound
    is one division per limit. Without ``fill`` a joint within its limits is left as it is.

    Raises
    ------
    DataError
        If an offset is outside its joint's position limits (naming the joint).
    """
    lo, hi = limits.position[:, 0], limits.position[:, 1]
    o = traj.offset
    outside = np.flatnonzero((o <= lo) | (o >= hi))
    if outside.size:
        i = int(outside[0])
        raise DataError(f"offset of joint {i + 1} ({o[i]:.6g}) is not inside its position limits [{lo[i]}, {hi[i]}]")
    b = _bounds(traj)
    with np.errstate(divide="ignore"):
        s = np.min(
            np.stack(
                [
                    (hi - o) / b["above"],
                    (o - lo) / b["below"],
                    limits.velocity / b["velocity"],
                    limits.acceleration / b["acceleration"],
                ]
            ),
            axis=0,
        )
    s = np.where(np.isfinite(s), s, 1.0) * (1.0 - 1e-9)  # a joint that does not move stays still
    return traj.scaled(s if fill else np.minimum(s, 1.0))


def _rest_bases(h: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Orthonormal bases (H, H-1) of the a with sum a = 0 and the b with sum l b = 0 (rest at t = 0)."""
    if h < 2:
        raise DataError(f"harmonics= must be at least 2 for a trajectory that starts at rest, got {h}")
    null = lambda row: np.linalg.svd(row[None, :])[2][1:].T  # noqa: E731
    return null(np.ones(h)), null(np.arange(1.0, h + 1))


def random_excitation(
    limits: ExcitationLimits,
    *,
    base_frequency: float,
    harmonics: int,
    seed: int,
    offset: ArrayLike | None = None,
    fill: bool = False,
) -> FourierTrajectory:
    """A seeded random Fourier trajectory at rest at t = 0, scaled to its limits: the baseline of a design.

    Its coefficients are standard normal in the rest-constrained subspace, and the whole trajectory is
    scaled by one factor until its tightest joint meets its tightest limit (with ``fill``, each joint
    is scaled to its own, as :func:`optimise_excitation` does with every candidate). The offset
    defaults to the middle of each joint's position range.
    """
    n = limits.position.shape[0]
    na, nb = _rest_bases(int(harmonics))
    rng = np.random.default_rng(seed)
    x = rng.standard_normal((2, n, harmonics - 1))
    o = limits.position.mean(axis=1) if offset is None else _array(offset, "offset", (n,))
    traj = FourierTrajectory(base_frequency, x[0] @ na.T, x[1] @ nb.T, o)
    filled = fit_to_limits(traj, limits, fill=True)
    if fill:
        return filled
    k = np.linalg.norm(np.hstack([filled.a, filled.b]), axis=1) / np.linalg.norm(np.hstack([traj.a, traj.b]), axis=1)
    return traj.scaled(float(np.min(k[np.isfinite(k)])))


def sample_times(duration: float, samples: int) -> NDArray[np.float64]:
    """``samples`` evenly spaced times over [0, duration) s."""
    if not (np.isfinite(duration) and duration > 0) or int(samples) < 2:
        raise DataError(f"duration= must be positive and samples= at least 2, got {duration!r}, {samples!r}")
    return np.arange(int(samples), dtype=float) * (float(duration) / int(samples))


def base_columns(Y: NDArray[np.float64], tol: float = BASE_TOL) -> NDArray[np.intp]:
    """Indices (increasing) of the independent columns of ``Y`` (M, P), by QR with column pivoting.

    Columns whose norm is below ``tol`` times the largest are zero (rounding); the others are scaled
    to unit norm, and a pivot below ``tol`` times the first ends the independent set.
    """
    from scipy.linalg import qr

    Y = np.asarray(Y, dtype=float)
    if Y.ndim != 2 or not np.all(np.isfinite(Y)):
        raise DataError(f"the regressor must be a finite 2-D array, got shape {Y.shape}")
    scale = np.linalg.norm(Y, axis=0)
    keep = np.flatnonzero(scale > tol * scale.max()) if scale.size and scale.max() > 0 else np.zeros(0, np.intp)
    _, r, piv = qr(Y[:, keep] / scale[keep], mode="economic", pivoting=True)
    d = np.abs(np.diag(r))
    rank = int(np.sum(d > tol * d[0])) if d.size else 0
    return np.sort(keep[piv[:rank]])


def reference_columns(regressor: Regressor, limits: ExcitationLimits, samples: int, seed: int = 0) -> NDArray[np.intp]:
    """The base columns of ``regressor``: :func:`base_columns` of its value on ``samples`` random states.

    The states are seeded draws uniform within the limits (positions in their range, velocities and
    accelerations up to their limits), so structural dependencies (a parameter that never acts, two that
    act only together) are found, whatever trajectory is later evaluated.
    """
    rng = np.random.default_rng(seed)
    n = limits.position.shape[0]
    q = rng.uniform(limits.position[:, 0], limits.position[:, 1], (samples, n))
    qd = rng.uniform(-1.0, 1.0, (samples, n)) * limits.velocity
    qdd = rng.uniform(-1.0, 1.0, (samples, n)) * limits.acceleration
    Y = np.asarray(regressor(q, qd, qdd), dtype=float)
    if Y.ndim != 2 or Y.shape[0] != samples * n or not np.all(np.isfinite(Y)):
        raise DataError(
            f"regressor(q, qd, qdd) must return a finite array of {samples * n} rows (N*n), got shape {Y.shape}"
        )
    return base_columns(Y)


def smooth_log_cond(Y: NDArray[np.float64], power: float = SMOOTHING) -> float:
    """The smooth upper bound of ``log(cond(Y))`` of power p (see the module): inf for a rank-deficient ``Y``."""
    from scipy.special import logsumexp

    s = np.linalg.svd(Y, compute_uv=False)
    if s[-1] <= 0:
        return float("inf")
    ls = np.log(s)
    return float((logsumexp(power * ls) + logsumexp(-power * ls)) / power)


def regressor_score(Y: NDArray[np.float64], criterion: str = "cond") -> float:
    """The criterion of a regressor ``Y`` (M, P): its condition number, or minus its log-determinant (of Y^T Y)."""
    s = np.linalg.svd(Y, compute_uv=False)
    if criterion == "cond":
        return float(s[0] / s[-1]) if s[-1] > 0 else float("inf")
    return float(-2.0 * np.sum(np.log(s))) if s[-1] > 0 else float("inf")


@dataclass(frozen=True, kw_only=True)
class ExcitationDesign:
    """An optimised excitation and how it was found.

    Attributes
    ----------
    trajectory : FourierTrajectory
        The optimised trajectory, within ``limits`` at every time.
    score, start_score : float
        The criterion (condition number, or minus the log-determinant) of the optimised trajectory and of
        the best random start, on the ``samples`` evaluation times.
    criterion : str
    smoothing : float or None
        The power of the smooth bound the search minimised first (``"cond"`` only), or None.
    columns : ndarray of int
        The regressor columns the criterion is computed on (:func:`reference_columns`: the base columns).
    limits : ExcitationLimits
    duration : float
        s; the evaluation times are ``samples`` evenly spaced over it.
    samples, evaluations, seed : int
        Evaluation times, regressor evaluations spent, and the seed of the random starts.
    """

    trajectory: FourierTrajectory
    score: float
    start_score: float
    criterion: str
    columns: NDArray[np.intp]
    limits: ExcitationLimits
    smoothing: float | None = None
    duration: float
    samples: int
    evaluations: int
    seed: int

    def to_dict(self) -> dict[str, Any]:
        return {
            "trajectory": self.trajectory.to_dict(),
            "criterion": self.criterion,
            "search": "Powell: "
            + (
                f"a smooth bound of the log condition number (power {self.smoothing:g}) for half the evaluations, then "
                if self.smoothing
                else ""
            )
            + ("the log condition number" if self.criterion == "cond" else "minus the log-determinant"),
            "score": self.score,
            "start_score": self.start_score,
            "columns": self.columns.tolist(),
            "limits": self.limits.to_dict(),
            "limit_check": f"guaranteed bounds on a grid of {GRID_PER_HARMONIC} samples per period of the "
            "highest harmonic (Bernstein margin)",
            "duration_s": self.duration,
            "samples": self.samples,
            "evaluations": self.evaluations,
            "seed": self.seed,
        }


def _evaluate_regressor(regressor: Regressor, traj: FourierTrajectory, t: NDArray[np.float64]) -> NDArray[np.float64]:
    q, qd, qdd = traj.evaluate(t)
    Y = np.asarray(regressor(q, qd, qdd), dtype=float)
    rows = len(t) * traj.n_joints
    if Y.ndim != 2 or Y.shape[0] != rows or not np.all(np.isfinite(Y)):
        raise DataError(f"regressor(q, qd, qdd) must return a finite array of {rows} rows (N*n), got shape {Y.shape}")
    return Y


class _Objective:
    """log(criterion) of the base columns, of the coefficients in the rest subspace, each candidate fitted to the limits."""

    def __init__(self, regressor: Regressor, limits: ExcitationLimits, t, frequency, harmonics, offset, criterion):
        self.regressor, self.limits, self.t, self.criterion = regressor, limits, t, criterion
        self.frequency, self.offset, self.free_offset = frequency, offset, offset is None
        self.na, self.nb = _rest_bases(harmonics)
        self.n, self.k = limits.position.shape[0], harmonics - 1
        self.columns = reference_columns(regressor, limits, max(len(t), 50))
        self.evaluations = 1
        self.best: tuple[float, NDArray[np.float64], float] | None = None  # value, x, score of the best call
        self.cap = np.inf  # the most evaluations: a call beyond raises _Spent

    def trajectory(self, x: NDArray[np.float64]) -> FourierTrajectory:
        """x: the coefficients (2 n (H-1)) in the rest subspace, then (if offsets are free) n offset variables."""
        c = x[: 2 * self.n * self.k].reshape(2, self.n, self.k)
        o = self.offset if self.offset is not None else self.limits.position.mean(axis=1)
        if self.free_offset:  # inside the middle 80 % of each range
            lo, hi = self.limits.position[:, 0], self.limits.position[:, 1]
            o = (lo + hi) / 2.0 + 0.4 * (hi - lo) * np.tanh(x[2 * self.n * self.k :])
        traj = FourierTrajectory(self.frequency, c[0] @ self.na.T, c[1] @ self.nb.T, o)
        return fit_to_limits(traj, self.limits, fill=True)

    def score(self, traj: FourierTrajectory) -> float:
        if self.evaluations >= self.cap:
            raise _Spent
        Y = _evaluate_regressor(self.regressor, traj, self.t)
        self.evaluations += 1
        return regressor_score(Y[:, self.columns], self.criterion)

    def smooth(self, x: NDArray[np.float64], power: float) -> float:
        """:func:`smooth_log_cond` of the base columns of ``x``'s trajectory (1e3 for a rank-deficient one)."""
        if self.evaluations >= self.cap:
            raise _Spent
        Y = _evaluate_regressor(self.regressor, self.trajectory(x), self.t)
        self.evaluations += 1
        v = smooth_log_cond(Y[:, self.columns], power)
        return v if np.isfinite(v) else 1e3

    def __call__(self, x: NDArray[np.float64]) -> float:
        s = self.score(self.trajectory(x))
        if self.criterion == "cond":
            v = float(np.log(s)) if np.isfinite(s) else 1e3
        else:
            v = s if np.isfinite(s) else 1e6
        if self.best is None or v < self.best[0]:  # kept, so that the result costs no evaluation more
            self.best = (v, np.array(x, dtype=float), s)
        return v


class _Spent(Exception):
    """The evaluation budget is spent (whatever the optimiser's own count says)."""


def _refined(
    obj: _Objective, x0s: list[NDArray[np.float64]], cap: int, smoothing: float | None
) -> tuple[float, NDArray[np.float64], float]:
    """The best start's score, then the best point and its score after Powell's refinement within ``cap`` calls
    of the regressor in all (0: no refinement): with ``smoothing``, on the smooth bound for half of what is left
    first, then on the condition number (see the module); the best call is kept, whichever phase made it."""
    from scipy.optimize import minimize

    def powell(f: Any, x: NDArray[np.float64], k: int) -> Any:
        return minimize(f, x, method="Powell", options={"maxfev": k, "xtol": 1e-3, "ftol": 1e-4})

    for x in x0s:
        obj(x)
    assert obj.best is not None
    start, x = obj.best[2], obj.best[1]  # the best random start
    obj.cap = cap
    with contextlib.suppress(_Spent):  # Powell stops at maxfev calls; the cap holds whatever its version does
        if smoothing and (left := cap - obj.evaluations) >= 2:
            obj(powell(lambda v: obj.smooth(v, smoothing), x, left // 2).x)  # scored: kept when it is the best
        if (left := cap - obj.evaluations) > 0:
            powell(obj, obj.best[1], left)
    _, x, score = obj.best
    return start, x, score


def _check_design(criterion: str, starts: int, max_evaluations: int, smoothing: float | None = None) -> None:
    if smoothing is not None and not (np.isfinite(smoothing) and smoothing > 0):
        raise DataError(f"smoothing= must be a positive power or None, got {smoothing!r}")
    if criterion not in EXCITATION_CRITERIA:
        raise DataError(f"criterion= must be one of {', '.join(EXCITATION_CRITERIA)}, got {criterion!r}")
    if int(starts) < 1 or not (int(max_evaluations) == 0 or int(max_evaluations) >= 1 + int(starts)):
        raise DataError(
            f"starts= must be >= 1 and max_evaluations= 0 (no refinement) or at least 1 + starts= (the reference "
            f"columns and the starts are evaluations too), got {starts!r}, {max_evaluations!r}"
        )


def optimise_excitation(
    regressor: Regressor,
    limits: ExcitationLimits,
    *,
    duration: float,
    harmonics: int = 5,
    samples: int = 200,
    base_frequency: float | None = None,
    criterion: str = "cond",
    seed: int = 0,
    starts: int = 3,
    max_evaluations: int = 1500,
    offset: ArrayLike | None = None,
    smoothing: float | None = SMOOTHING,
) -> ExcitationDesign:
    """The Fourier excitation that minimises the regressor's condition number (or maximises its log-det).

    Parameters
    ----------
    regressor : callable
        ``regressor(q, qd, qdd) -> Y``, q, qd, qdd of shape (N, n), Y of shape (N*n, P).
    limits : ExcitationLimits
        Respected at every time (see the module).
    duration : float
        Length of the trajectory, s; the regressor is evaluated at ``samples`` evenly spaced times over it.
    harmonics, base_frequency : int, float
        H >= 2; f, Hz (default 1 / duration: one period).
    criterion : {"cond", "logdet"}
    seed, starts : int
        ``starts`` seeded random starts (standard normal coefficients, offsets at mid-range); the best
        one is refined by Powell's derivative-free method (the criterion has kinks where a joint's
        tightest limit changes, and sign(qd) columns jump). ``max_evaluations`` caps every regressor call:
        one for the reference columns, one per start, and the refinement's (at most
        ``max_evaluations - 1 - starts``); the result's ``evaluations`` is their count. 0: no
        refinement (the best start, ``1 + starts`` calls).
    offset : array_like, shape (n,), optional
        Mean positions, rad or m, held; default: optimised within the middle 80 % of each range.
    smoothing : float or None
        With ``criterion="cond"``, the power p of the smooth bound minimised for the first half of the
        evaluations (:data:`SMOOTHING`; see the module); None: the condition number from the start.

    Raises
    ------
    DataError
        For an unknown criterion, bad counts, or a regressor of the wrong shape.
    """
    _check_design(criterion, starts, max_evaluations, smoothing)
    t = sample_times(duration, samples)
    f, n = 1.0 / float(duration) if base_frequency is None else float(base_frequency), limits.position.shape[0]
    held = None if offset is None else _array(offset, "offset", (n,))
    obj = _Objective(regressor, limits, t, f, int(harmonics), held, criterion)
    rng = np.random.default_rng(seed)
    x0s = [np.r_[rng.standard_normal(2 * n * obj.k), np.zeros(n if obj.free_offset else 0)] for _ in range(starts)]
    smooth = float(smoothing) if smoothing and criterion == "cond" else None
    with blas_threads(len(t) * n * len(obj.columns)):  # small SVDs: BLAS threads cost more than they save
        start, x, score = _refined(obj, x0s, int(max_evaluations), smooth)
    traj = obj.trajectory(x)
    return ExcitationDesign(trajectory=traj, score=score, start_score=start, criterion=criterion, columns=obj.columns,
                            limits=limits, smoothing=smooth, duration=float(duration), samples=int(samples), evaluations=obj.evaluations,
                            seed=int(seed))  # fmt: skip

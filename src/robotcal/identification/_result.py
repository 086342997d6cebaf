"""The outcome of an identification: the frozen result type and its construction from the fit."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robotcal.core import format_value
from robotcal.identification._fixed_point import Fit, noise_level
from robotcal.identification._identifiability import IdentifiabilityReport, triangle
from robotcal.identification._measurement import BlockStats, measurement_type
from robotcal.identification._problem import chi_points, loss_name, psi_moment, robust_scale
from robotcal.identification._steps import Iteration, State
from robotcal.kinematics import parameter_jacobian, position_jacobian
from robotcal.model import RobotModel
from robotcal.params import ParameterSpace

AMPLIFICATION_WARN = 10.0
"""The result warns when a parameter's standard error is this many times the one it would have
if its Jacobian column were orthogonal to the others (the root of its variance inflation
factor) ..."""
STD_WARN = 0.1
"""... and that standard error is above this fraction of its nominal uncertainty: only then does
noise reach a reported parameter amplified."""
_SETUP_PREFIXES = ("base_", "marker")
"""How the names of the set-up's ``frame`` and ``markers`` blocks start (``RobotModel.setup_names``)."""

CORRELATION_WARN = 0.95
"""Pairs of identified parameters whose correlation exceeds this in magnitude are flagged."""


@dataclass(frozen=True, kw_only=True)
class IdentificationResult:
    """Outcome of :func:`~robotcal.identification.identify` (frozen); serialises with :meth:`to_dict`.

    Attributes
    ----------
    model_name : str
        Name of the model that was calibrated.
    names : list of str
        Identified parameters (the base set), shape (k,): the robot's, then the nuisance
        parameters of the measurement set-up (``bar_length``, ``plane_<name>_u/v/d``).
    units : list of str
        Their units (``'m'``, ``'rad'``, ...).
    initial, identified, std : ndarray, shape (k,)
        Starting values, identified values and standard errors (SI).
    parameters : ndarray, shape (P,)
        The robot's own parameter vector after the fit; the set-up's frame and markers are in
        :attr:`setup` (:meth:`calibrated_model` applies both).
    status : {'converged', 'max_iterations', 'stalled', 'diverged', 'singular'}
        ``stalled``: no step along the Gauss-Newton direction lowers the cost.
    message : str
        Why the iteration stopped; for ``converged`` it names the test (step or cost).
    iterations : int
    history : list of Iteration
    singular_values : ndarray, shape (k,)
        Singular values of the final scaled, weighted Jacobian, m per nominal uncertainty.
    condition_number : float
    residuals : ndarray, shape (N, d)
        Measured minus model (m; and rad for orientation rows) at the solution, unwhitened:
        the rows of every block stacked, each padded with zeros to the widest block's d
        (``blocks`` holds each block's own).
    covariance : ndarray, shape (k, k)
        Parameter covariance, SI squared.
    correlation : ndarray, shape (k, k)
    noise_sigma : float
        Standard deviation of the whitened residuals used for the covariance: estimated from
        the residuals, or the one given; 1 where each quantity is whitened by its own estimate
        (several quantities, no weights: ``noise_sigmas`` holds the noise).
    noise_sigma_source : {'estimated', 'given'}
    noise_sigma_rule : str
        How an estimated noise level treats a robust loss's rows ('' for the linear loss or a given
        noise): Huber's proposal 2, so that an outlier's share is bounded.
    identifiability : IdentifiabilityReport
        The analysis of the parameters asked for, at the start and, when parameters were held,
        again at the solution (the last one that decided the base set).
    unidentifiable : list of str
        Parameters asked for but held at nominal.
    weights : ndarray, shape (N,)
        Final robust weight of each pose (1 for the linear loss).
    outlier_scores : ndarray, shape (N,)
        Residual norm of each pose over the robust noise scale.
    outliers : ndarray of bool, shape (N,)
        Poses whose score exceeds the 99.9 % point of a clean residual.
    method, loss : str
    warnings : list of str
    quantities : tuple of str
        What was fitted: ``('position',)`` or ``('position', 'orientation')``.
    noise_sigmas : dict of str to float
        Per-axis noise of each fitted quantity, SI (m, rad): estimated from its own residuals,
        or implied by the weights or covariance given.
    covariance_factor : ndarray, shape (k, k)
        ``L`` with ``covariance = L.T @ L``: propagate uncertainty through it, so that no
        variance can come out negative.
    base_set_rounds : list of str
        How the base set changed from round to round of the fixed point (information, not a
        warning; a set that did not settle is also a warning).
    blocks : tuple of BlockStats
        Per measurement block: kind, count, RMS, noise, residuals and kind-specific results.
    space_names : tuple of str, shape (S,)
        Every parameter of the space: the robot's, then the nuisance blocks'.
    space_values : ndarray, shape (S,)
        Their values after the fit, SI.
    prior : dict
        The prior in force (:mod:`robotcal.identification._prior`): ``rule`` (``estimated``,
        ``fixed`` or ``off``), per family its ``scale``, ``factor`` and resulting ``std`` (SI), each
        fitted parameter's ``data_fraction`` and the ``weakly_determined`` ones.
    exact_quantities : dict of str to dict
        The quantities whose residuals are below what a measurement resolves (exact data, such as a
        simulator's orientations): per quantity its ``estimate`` and the noise it was weighted as
        (``weighted_as``, its floor), SI. They are fitted as near-constraints; the noise level and
        the covariance come from the other quantities' residuals, each on its own degrees of freedom.
    jacobian_check : dict or None
        With ``identify(check_jacobian=True)``: the worst column of the measurement models'
        Jacobians against finite differences (``parameter``, ``kind``, ``block``, ``relative_error``).
    """

    model_name: str
    names: list[str]
    units: list[str]
    initial: NDArray[np.float64]
    identified: NDArray[np.float64]
    std: NDArray[np.float64]
    parameters: NDArray[np.float64]
    status: str
    message: str
    iterations: int
    history: list[Iteration] = field(default_factory=list)
    singular_values: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    condition_number: float = float("inf")
    residuals: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 3)))
    covariance: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 0)))
    correlation: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 0)))
    noise_sigma: float = 0.0
    noise_sigma_source: str = "estimated"
    noise_sigma_rule: str = ""
    identifiability: IdentifiabilityReport | None = None
    unidentifiable: list[str] = field(default_factory=list)
    weights: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    outlier_scores: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    outliers: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))
    method: str = "gauss-newton"
    loss: str = "linear"
    warnings: list[str] = field(default_factory=list)
    quantities: tuple[str, ...] = ("position",)
    noise_sigmas: dict[str, float] = field(default_factory=dict)
    covariance_factor: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 0)))
    base_set_rounds: list[str] = field(default_factory=list)
    blocks: tuple[BlockStats, ...] = ()
    space_names: tuple[str, ...] = ()
    space_values: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    prior: dict[str, Any] = field(default_factory=lambda: {"rule": "off"})
    jacobian_check: dict[str, Any] | None = None
    exact_quantities: dict[str, dict[str, float]] = field(default_factory=dict)

    @property
    def converged(self) -> bool:
        """True when a convergence test was met."""
        return self.status == "converged"

    @property
    def rms_residual(self) -> float:
        """RMS of the per-pose position error norm at the solution, m."""
        r = self.residuals[:, :3]
        return float(np.sqrt(np.mean(np.sum(r**2, axis=1)))) if len(r) else 0.0

    def stands_for(self, name: str) -> str:
        """What the estimate of ``name`` determines: itself, or itself plus the held parameters it absorbs.

        ``'d5 + 0.997 d3'`` for a base parameter that stands for a combination
        (:attr:`IdentifiabilityReport.combinations`); its standard error is the combination's.
        """
        combo = self.identifiability.combinations.get(name, {}) if self.identifiability else {}
        terms = [f"{'+' if c >= 0 else '-'} {abs(c):.3g} {j}" for j, c in combo.items() if abs(c) >= 1e-3]
        return " ".join([name, *terms])

    def label(self, name: str) -> str:
        """``name``, with the combination it stands for in brackets: ``'d5 (+0.997 d3)'``."""
        full = self.stands_for(name)
        return name if full == name else f"{name} ({full[len(name) + 1 :].replace('+ ', '+').replace('- ', '-')})"

    def high_correlations(self, threshold: float = CORRELATION_WARN) -> list[tuple[str, str, float]]:
        """Pairs of identified parameters with ``|correlation| > threshold``, strongest first."""
        C = np.asarray(self.correlation)
        rows, cols = np.triu_indices(len(self.names), 1)  # every pair once, in row order
        hit = np.abs(C[rows, cols]) > threshold
        pairs = [(self.names[i], self.names[j], float(C[i, j])) for i, j in zip(rows[hit], cols[hit])]
        return sorted(pairs, key=lambda p: -abs(p[2]))

    @property
    def nuisance(self) -> dict[str, float]:
        """The parameters the measurement models added (a bar length, the planes) after the fit, SI.

        The set-up's device frame and marker offsets are in :attr:`setup`.
        """
        P = len(self.parameters)
        return {
            n: float(v)
            for n, v in zip(self.space_names[P:], self.space_values[P:])
            if not n.startswith(_SETUP_PREFIXES)
        }

    @property
    def setup(self) -> dict[str, float]:
        """The set-up's device frame (``base_*``) and marker offsets (``marker*``) after the fit, SI.

        Corrections of the nominal base and markers; 0 where they were held.
        """
        P = len(self.parameters)
        return {
            n: float(v) for n, v in zip(self.space_names[P:], self.space_values[P:]) if n.startswith(_SETUP_PREFIXES)
        }

    def planes(self) -> dict[str, tuple[NDArray[np.float64], float]]:
        """Every identified plane by name: unit normal (3,) and offset (m), ``n . p = offset``."""
        return {
            p["name"]: (np.array(p["normal"]), float(p["offset_m"]))
            for b in self.blocks
            for p in b.extra.get("planes", [])
        }

    def calibration_vector(self, model: RobotModel) -> tuple[ParameterSpace, NDArray[np.float64]]:
        """The calibration space of ``model`` (robot, frame, markers) and its values after the fit, shape (C,).

        ``compile_chain(model, space)`` with this vector predicts what the fitted model does,
        device frame included.
        """
        space = ParameterSpace.from_model(model)
        values = dict(zip(model.parameter_names, self.parameters)) | self.setup
        return space, np.array([values.get(n, v) for n, v in zip(space.names, space.nominal)], dtype=float)

    def calibrated_model(self, model: RobotModel) -> RobotModel:
        """``model`` with the identified parameters, as a new description.

        ``model`` must be the model that was fitted: the set-up's values are corrections of its
        base and markers. After :func:`~robotcal.calibrate`, that is the registered
        ``CalibrationResult.model``, not the nominal one (``CalibrationResult.calibrated`` does it).

        The robot's parameters become its joints and tool; the device frame found is folded
        into its base (the calibrated model predicts in the device's frame) and the markers'
        offsets into its markers.
        """
        return model.with_parameters({**dict(zip(model.parameter_names, self.parameters)), **self.setup})

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (SI units)."""
        finite = lambda v: float(v) if np.isfinite(v) else None  # noqa: E731
        return {
            "model": self.model_name,
            "status": self.status,
            "message": self.message,
            "method": self.method,
            "loss": self.loss,
            "iterations": self.iterations,
            "parameters": [
                {"name": n, "unit": u, "initial": float(a), "identified": float(b), "std": float(s)}
                | ({"stands_for": self.stands_for(n)} if self.stands_for(n) != n else {})
                for n, u, a, b, s in zip(self.names, self.units, self.initial, self.identified, self.std)
            ],
            "prior": self.prior,
            "unidentifiable": list(self.unidentifiable),
            "identifiability": self.identifiability.to_dict() if self.identifiability else None,
            "rms_residual_m": self.rms_residual,
            "noise_sigma": self.noise_sigma,
            "noise_sigma_source": self.noise_sigma_source,
            **({"noise_sigma_rule": self.noise_sigma_rule} if self.noise_sigma_rule else {}),
            "quantities": list(self.quantities),
            "noise_sigmas": dict(self.noise_sigmas),
            **({"exact_quantities": self.exact_quantities} if self.exact_quantities else {}),
            "base_set_rounds": list(self.base_set_rounds),
            "covariance": self.covariance.tolist(),
            "correlation": self.correlation.tolist(),
            "high_correlations": [{"a": a, "b": b, "correlation": c} for a, b, c in self.high_correlations()],
            "singular_values": [float(s) for s in self.singular_values],
            # JSON has no infinity: an exactly singular Jacobian reports null
            "condition_number": finite(self.condition_number),
            "poses": {
                "count": int(len(self.residuals)),
                "weights": self.weights.tolist(),
                "outlier_scores": self.outlier_scores.tolist(),
                "outliers": np.flatnonzero(self.outliers).tolist(),
            },
            "history": [asdict(h) for h in self.history],
            "blocks": [b.to_dict() for b in self.blocks],
            "nuisance": self.nuisance,
            "setup": self.setup,
            "warnings": list(self.warnings),
        } | ({"jacobian_check": self.jacobian_check} if self.jacobian_check is not None else {})


def _fmt(value: float, unit: str) -> str:
    return format_value(value, unit, ".3g", small=True)  # mm, mrad, ppm, ...


def _amplification(Aw: NDArray[np.float64], std: NDArray[np.float64], sigma: float) -> NDArray[np.float64]:
    """Each parameter's standard error over the one it would have if its column were orthogonal to
    the others (the square root of its variance inflation factor), shape (k,)."""
    norms = np.linalg.norm(Aw, axis=0)
    alone = np.where(norms > 0, sigma / np.where(norms > 0, norms, 1.0), np.inf)
    with np.errstate(invalid="ignore", divide="ignore"):
        amp = np.where(alone > 0, std / alone, 1.0)
    return np.where(np.isfinite(amp), amp, 1.0)


@dataclass(frozen=True, kw_only=True)
class _Covariance:
    Aw: NDArray[np.float64]
    sv: NDArray[np.float64]
    cond: float
    sigma: float
    source: str
    L: NDArray[np.float64]
    cov: NDArray[np.float64]
    std: NDArray[np.float64]
    corr: NDArray[np.float64]


def _covariance(fit: Fit, known_noise: float | None, warnings: list[str]) -> _Covariance:
    """Singular values, noise level and the parameter covariance (as its factor) at the solution."""
    problem, state, k = fit.problem, fit.state, len(fit.idx)
    scales = problem.space.scales[fit.idx]
    m_eq = problem.n_equations
    Aw = problem.real_rows(state.A if state.loss == "linear" else state.A * np.sqrt(state.w)[:, None, None])
    R = triangle(Aw * scales)  # the same singular values and right vectors, on k rows
    D = fit.prior.rows(fit.idx) * scales  # sigma / (factor tau), scaled; the prior's sigma is this sigma (0 if off)
    prior = bool(np.any(D > 0))
    Vt: NDArray[np.float64] | None = None
    if prior:  # the data's singular values only: the right vectors are those of the data's and the prior's rows
        sv = np.asarray(np.linalg.svd(R, compute_uv=False), dtype=float)
    else:
        _, sv, Vt = np.linalg.svd(R, full_matrices=False)
    cond = float(sv[0] / sv[-1]) if sv.size and sv[-1] > 0 else float("inf")
    if known_noise is not None:
        sigma, source = float(known_noise), "given"
    elif fit.block_sigmas is not None:
        sigma, source = 1.0, "estimated"  # each quantity whitened by its own estimate (block_sigmas)
    elif fit.prior.active:
        sigma, source = fit.prior.sigma, "estimated"  # with the prior's rows: the marginal-likelihood estimate
    else:
        sigma, source = noise_level(state, k, m_eq, problem.dims), "estimated"
        if m_eq - k == 0:
            warnings.append(f"{m_eq} equations for {k} parameters: no redundancy, so no uncertainty estimate")
    # The posterior: the data's rows and the prior's, sigma^2 (Js^T Js + D^2)^-1 in scaled units.
    # cov = L^T L with L = sigma S^-1 V^T diag(scales): a factor, so no variance can be negative
    s_post = sv
    if prior:
        _, s_post, Vt = np.linalg.svd(np.vstack([R, np.diag(D)]), full_matrices=False)
    assert Vt is not None
    L = sigma * (Vt / np.where(s_post > 0, s_post, np.inf)[:, None]) * scales
    cov = L.T @ L
    std = np.sqrt(np.sum(L**2, axis=0))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(std, std)
    corr = np.where(np.isfinite(corr), corr, 0.0)
    np.fill_diagonal(corr, 1.0)
    return _Covariance(Aw=Aw, sv=sv, cond=cond, sigma=sigma, source=source, L=L, cov=cov, std=std, corr=corr)


def _noise_rule(state: State, source: str, d: int) -> str:
    """The result's statement of how the noise level was estimated under a robust loss ('' otherwise)."""
    if source != "estimated" or state.loss == "linear":
        return ""
    return (
        f"{loss_name(state.loss)} loss: Huber's proposal 2, sigma^2 = sum(psi(u)^2) s^2 / ((n - k) beta), "
        f"psi(u) = w(u) u, beta = E[psi^2] / d of a clean row = {psi_moment(state.loss, d):.4f} (d = {d}); "
        "an outlier adds a bounded share (the noise level, the per-quantity whitening and the prior's sigma)"
    )


def _noise_sigmas(fit: Fit, sigma: float) -> dict[str, float]:
    """Per-axis noise of every quantity of every block, SI: estimated, or implied by the whitening."""
    if fit.block_sigmas is not None:
        return {q: float(s * sigma) for q, s in fit.block_sigmas.items()}
    out = {}
    for name, i, cols in fit.problem.quantities():
        Winv = np.linalg.inv(fit.problem.blocks[i].whitener)
        per_axis = sigma * np.sqrt(np.diag(Winv @ Winv.T))  # SI noise of each axis implied by the whitening
        out[name] = float(np.sqrt(np.mean(per_axis[cols] ** 2)))
    return out


def _block_stats(fit: Fit, noise: dict[str, float]) -> tuple[BlockStats, ...]:
    """Per-block statistics at the solution."""
    problem, phi = fit.problem, fit.state.phi
    names = problem.quantities()
    out = []
    for i, (b, rows) in enumerate(zip(problem.blocks, problem.block_rows())):
        m = b.measurement
        r = fit.state.r[rows, : m.dim]
        rms = float(np.sqrt(np.mean(np.sum(r[:, :3] ** 2, axis=1)))) if len(r) else 0.0
        extra = m.describe(phi[b.nuisance])
        sig = {q: noise[q] for q, j, _ in names if j == i and q in noise}
        out.append(
            BlockStats(kind=m.kind, count=len(m), rms=rms, noise_sigmas=sig, weight=b.weight, residuals=r, extra=extra)
        )
    return tuple(out)


STRUCTURE_POSES = 100
"""Random poses within the joint limits on which a held parameter is judged structural (no poses
determine it) or a matter of these poses."""


def structural(fit: Fit) -> list[str] | None:
    """The held parameters that no poses can determine: on :data:`STRUCTURE_POSES` random poses, their
    column still lies in the span of the base set's.

    None where that cannot be judged from poses alone: data other than points and poses (distances,
    planes see other combinations), or marker offsets.
    """
    problem, report = fit.problem, fit.report
    models = [b.measurement for b in problem.blocks]
    tool = [m.tool_rows for m in models]
    if any(t is None for t in tool) or any(n.startswith("marker") for n in report.names):
        return None
    rows = max(t for t in tool if t is not None)
    space, model = problem.space, problem.model
    lim = model.sampling_limits
    q = lim[:, 0] + (lim[:, 1] - lim[:, 0]) * np.random.default_rng(0).random((STRUCTURE_POSES, model.n_joints))
    at = [space.index(n) for n in (*report.base, *report.unidentifiable)]  # base first
    # every column: the kinematics' columns= costs more than it saves for 28 of 47 (20 December 2026)
    _, J = (position_jacobian if rows == 3 else parameter_jacobian)(problem.chain, q, fit.state.phi)
    BH = J[:, :rows, at].reshape(-1, len(at)) * space.scales[at]
    # [B H] = Q R: what of H's columns the base set's span leaves is R's lower right block, their norms R's columns'
    R = triangle(BH)
    kb = len(report.base)
    left, norms = np.linalg.norm(R[kb:, kb:], axis=0), np.linalg.norm(R[:, kb:], axis=0)
    tiny = STRUCTURE_FLOOR * np.sqrt(len(BH))  # a column of rounding (a tool turned about its own point)
    return [
        n for n, r, a in zip(report.unidentifiable, left, norms) if r <= STRUCTURE_TOL * max(a, 1e-300) or a <= tiny
    ]


STRUCTURE_TOL = 1e-6
"""A held parameter's scaled column within this relative distance of the base set's span is structural."""

STRUCTURE_FLOOR = 1e-12
"""m per nominal uncertainty and per row: a held parameter whose scaled column is smaller moves no point by more
than rounding on any pose, and is structural too."""


def _held_warning(fit: Fit) -> str:
    """What is held at nominal: what no poses determine (the structure), and what these poses do not."""
    report = fit.report
    never = structural(fit)
    if never is None:
        return report.describe()
    these = [n for n in report.unidentifiable if n not in never]
    parts = []
    if never:
        combos = []
        for b, combo in report.combinations.items():
            terms = [
                f"{'+' if c >= 0 else '-'} {abs(c):.3g} {j}" for j, c in combo.items() if j in never and abs(c) >= 1e-2
            ]
            if terms:
                combos.append(" ".join([b, *terms]))
        parts.append(
            f"{NEVER}{', '.join(never)}, held at nominal"
            + (f" (the base parameters stand for {'; '.join(combos)})" if combos else "")
        )
    if these:
        parts.append(
            f"not determined by these poses, though other poses would: {', '.join(these)}, held at nominal; "
            f"`robotcal poses --params {','.join(these[:8])}` designs poses that determine them"
        )
    return "; ".join(parts)


NEVER = "not identifiable by any poses: "
"""How the warning on what no poses determine begins (:func:`without_fixed` reads it)."""


def without_fixed(warnings: list[str], fixed: list[str]) -> list[str]:
    """``warnings`` with the parameters ``fixed`` left out of the "not identifiable by any poses" part.

    A closed-form registration (:func:`~robotcal.calibrate` with ``frame="fit"``) sets the device frame
    and the tool point; such a parameter that no poses tell from the robot's (``base_z`` beside ``d1``)
    is fixed there, not held at nominal: a note of the frame rule says so, not a warning. The other
    held parameters and their combinations stay; a warning left with nothing is dropped.
    """
    out = []
    for w in warnings:
        if not w.startswith(NEVER) or not fixed:
            out.append(w)
            continue
        head, _, rest = w[len(NEVER) :].partition(", held at nominal")
        combos, _, tail = rest.partition(")") if rest.startswith(" (the base parameters stand for ") else ("", "", rest)
        names = [n for n in head.split(", ") if n not in fixed]
        kept = [c for c in combos.removeprefix(" (the base parameters stand for ").split("; ") if c]
        kept = [c for c in kept if not any(c.endswith(f" {n}") or f" {n} " in c for n in fixed)]
        part = f"{NEVER}{', '.join(names)}, held at nominal" + (
            f" (the base parameters stand for {'; '.join(kept)})" if kept else ""
        )
        text = (part if names else "") + (tail if names else tail.removeprefix("; "))
        if text:
            out.append(text)
    return out


def _weak_warning(fit: Fit) -> str:
    """The parameters the prior decides more than the data do, with their joints and the command that designs poses for them."""
    weak = fit.prior.weak()
    if not weak:
        return ""
    model = fit.problem.model
    joints = []
    for n in weak:
        row = model.parameter_joint(n) if n in model.parameter_names else None
        if row is not None and model.joints[row].name not in joints:
            joints.append(model.joints[row].name)
    shown = ", ".join(f"{n} ({fit.prior.gamma[n]:.2f})" for n in weak[:8]) + (" ..." if len(weak) > 8 else "")
    where = f"add poses that move joint(s) {', '.join(joints)} and the joints before them; " if joints else ""
    return (
        f"weakly determined by these poses: {shown} (data fraction: 1 = the data alone, 0 = the prior alone); "
        f"the prior keeps them near nominal and their standard errors say how little is known; "
        f"{where}`robotcal poses --params {','.join(weak[:8])}` designs poses that determine them"
    )


def _no_scale(fit: Fit) -> str:
    """``plane contacts alone fix no scale (why)``: the data that fix no scale, by their types' labels."""
    types = list(dict.fromkeys(measurement_type(b.measurement.kind) for b in fit.problem.blocks))
    labels = " and ".join(f"{t.label}s" if t else "these data" for t in types)
    notes = "; ".join(t.scale_note for t in types if t and t.scale_note)
    return f"{labels} alone fix no scale" + (f" ({notes})" if notes else "")


def exact_floor(fit: Fit, quantity: str) -> float:
    """The noise (SI) that the exact ``quantity`` of ``fit`` was weighted as: its floor."""
    return float(fit.block_sigmas[quantity]) if fit.block_sigmas else 0.0


def _exact(fit: Fit) -> dict[str, dict[str, float]]:
    """``exact_quantities`` of the result: each floored quantity's estimate and the noise it was weighted as, SI."""
    return {q: {"estimate": float(raw), "weighted_as": exact_floor(fit, q)} for q, raw in fit.floored.items()}


def _parameter_warnings(fit: Fit, c: _Covariance) -> list[str]:
    """The base set that did not settle, the parameters held, and noise amplified into parameters."""
    space, idx, report = fit.problem.space, fit.idx, fit.report
    scales = space.scales[idx]
    warnings = [fit.notes[-1]] if not fit.settled else []
    if not any(b.measurement.fixes_scale for b in fit.problem.blocks):
        warnings.append(
            f"{_no_scale(fit)}: the scale is "
            "that of the lengths held at nominal; hold a long link across the arm, or add points or ball-bar distances"
        )
    units = fit.problem.units()
    others = [q for q in (fit.block_sigmas or {}) if q not in fit.floored]
    for q, raw in fit.floored.items():
        unit = units.get(q, "m")
        warnings.append(
            f"{q}: residuals at {_fmt(raw, unit)}, below what a measurement resolves: exact data, fitted as a "
            f"near-constraint weighted at its floor, noise {_fmt(exact_floor(fit, q), unit)} (1e-9 SI, or 1e-6 of "
            f"another quantity's noise); the noise level and the standard errors come from the "
            f"{' and '.join(others) or 'other'} residuals alone, on their own degrees of freedom; "
            "if these data are not exact, give their noise (weights= in Python)"
        )
    if report.unidentifiable:
        warnings.append(_held_warning(fit))
    weak = _weak_warning(fit)
    if weak:
        warnings.append(weak)
    amp = _amplification(c.Aw, c.std, c.sigma)
    bad = [i for i in range(len(idx)) if amp[i] > AMPLIFICATION_WARN and c.std[i] > STD_WARN * scales[i]]
    if bad:
        shown = ", ".join(
            f"{space.names[idx[i]]} ({amp[i]:.0f}x, std {_fmt(c.std[i], space.units[idx[i]])})"
            for i in sorted(bad, key=lambda i: -amp[i])[:6]
        )
        warnings.append(
            f"the poses determine the parameters poorly: noise reaches {len(bad)} of them amplified "
            f"(condition number {c.cond:.0f}): {shown}; see the standard errors, or use better-spread poses"
        )
    return warnings


def build_result(fit: Fit, phi0: NDArray[np.float64], known_noise: float | None) -> IdentificationResult:
    """Uncertainty, diagnostics and warnings of the fit at its solution."""
    problem, state, idx, report = fit.problem, fit.state, fit.idx, fit.report
    space, P = problem.space, len(problem.model.parameter_names)
    warnings: list[str] = []
    c = _covariance(fit, known_noise, warnings)
    k, rw, scale_now = len(idx), state.rw, state.loss_scale
    scale_now = scale_now if scale_now is not None else robust_scale(rw, k, problem.resolution, problem.dims)
    scores = np.linalg.norm(rw, axis=1) / scale_now if scale_now > 0 else np.zeros(len(rw))
    flags = scores > chi_points(0.999, problem.dims, rw.shape[1])
    noise = _noise_sigmas(fit, c.sigma)
    warnings += _parameter_warnings(fit, c)
    result = IdentificationResult(
        model_name=problem.model.name,
        names=[space.names[i] for i in idx],
        units=[space.units[i] for i in idx],
        initial=phi0[idx],
        identified=state.phi[idx],
        std=c.std,
        parameters=state.phi[:P],
        status=state.status,
        message=state.message,
        iterations=len(fit.history),
        history=fit.history,
        singular_values=c.sv,
        condition_number=c.cond,
        residuals=state.r,
        covariance=c.cov,
        correlation=c.corr,
        noise_sigma=c.sigma,
        noise_sigma_source=c.source,
        noise_sigma_rule=_noise_rule(state, c.source, problem.width),
        identifiability=report,
        unidentifiable=list(report.unidentifiable),
        weights=state.w,
        outlier_scores=scores,
        outliers=flags,
        method=state.method,
        loss=loss_name(state.loss),
        warnings=warnings,
        quantities=tuple(noise),
        noise_sigmas=noise,
        covariance_factor=c.L,
        base_set_rounds=list(fit.notes),
        blocks=_block_stats(fit, noise),
        space_names=space.names,
        space_values=state.phi,
        prior=fit.prior.to_dict(space) | {"summary": fit.prior.describe(space)},
        exact_quantities=_exact(fit),
    )
    pairs = result.high_correlations()
    if pairs:
        shown = ", ".join(f"{a}/{b} ({x:+.3f})" for a, b, x in pairs[:5])
        warnings.append(
            f"{len(pairs)} highly correlated parameter pair(s), |correlation| > {CORRELATION_WARN}: {shown}"
        )
    if flags.any():
        what = "pose(s)" if all(b.kind in ("point", "pose") for b in result.blocks) else "row(s)"
        warnings.append(f"{int(flags.sum())} {what} flagged as outliers: {np.flatnonzero(flags)[:20].tolist()}")
    return result

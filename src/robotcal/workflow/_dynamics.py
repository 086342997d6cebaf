"""The dynamic identification case on a simulated as-built twin: ``robotcal dynamics --simulate`` in Python.

:func:`simulated_dynamics` runs the whole case on a built-in (or any) arm:

1. the **truth**: an as-built twin whose link inertials and joint friction are drawn with the seed
   (:func:`robotcal.simulation.as_built_dynamics`); it only drives the simulator;
2. the **estimator's start**: the nominal robot with its dynamic families (its file's inertials, and
   its file's friction or zero: :func:`robotcal.model.with_dynamics`, :func:`dynamics_start`), a separate object;
3. an **excitation** designed on the *nominal* regressor (:func:`robotcal.design.optimise_excitation`),
   and a **held-out** trajectory, a seeded random Fourier series of the same length and limits;
4. both **simulated in MuJoCo** (:func:`robotcal.simulation.simulate_torques`: tracking servos,
   viscous and Coulomb friction, the rotor inertia, white torque noise), and each log **filtered**
   as a real one (:func:`robotcal.measure.filter_log`: zero-phase Butterworth, central differences);
5. **identified** on the excitation (:func:`robotcal.workflow.calibrate` of ``inertia,friction``, with
   the held-out trajectory as its hold-out: the data are the two logs end to end and the hold-out
   fraction is the second one's), optionally **physically consistent**
   (:func:`robotcal.identification.physical_fit`);
6. **validated** on the held-out trajectory: measured against predicted torque per joint, and the
   identified robot's MJCF (:func:`robotcal.io.mjcf_string`, compiled by MuJoCo) **simulated again**
   along it, noise-free, and compared with the measured torques.

Only after the fit is the truth compared with the estimate (:attr:`DynamicsCase.validation`: the
held-out RMS against the noise-free torques, and the friction coefficients); nothing of the truth
reaches the estimator but the measured torques.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robotcal.core import DataError
from robotcal.design import (
    ExcitationDesign,
    FourierTrajectory,
    excitation_limits,
    optimise_excitation,
    random_excitation,
)
from robotcal.identification import PhysicalFit, physical_fit
from robotcal.kinematics import joint_torques, torque_regressor
from robotcal.measure import Drive, TorqueData, TorqueLog, filter_log
from robotcal.model import (
    Motors,
    RobotModel,
    coupled_motors,
    dynamic_names,
    inertial_parameters,
    joint_friction,
    with_dynamics,
    with_motors,
)
from robotcal.simulation import DynamicSpread, LogFormat, SimulatedTorques, as_built_dynamics, simulate_torques
from robotcal.workflow._calibrate import calibrate
from robotcal.workflow._dynamic_arrays import base_values
from robotcal.workflow._result import CalibrationResult

_Array = NDArray[np.float64]


@dataclass(frozen=True, kw_only=True)
class DynamicsPlan:
    """What :func:`simulated_dynamics` simulates and how it filters.

    Attributes
    ----------
    duration : float
        s of the excitation, and of the held-out trajectory.
    harmonics : int
        Of both Fourier trajectories (base frequency 1 / duration).
    velocity, acceleration : float
        Joint limits of both trajectories, rad/s and rad/s^2 (positions: the model's).
    sample_rate : float
        Hz of the simulated logs.
    noise : float
        Standard deviation of the white torque noise on every joint, N m.
    cutoff : float
        Hz, the filter's cut-off; ``decimate`` keeps every K-th filtered sample.
    decimate : int
        25: 40 Hz from 1 kHz, twice the cut-off, so that neighbouring residuals are nearly independent
        and the standard errors mean what they say (at 200 Hz they were about 2 times too small).
    dead_band : float
        rad/s: samples where some joint moves slower are dropped (:func:`robotcal.measure.filter_log`).
        MuJoCo's dry friction (``frictionloss``, a constraint) stays below ``fc`` there: 0.15-0.40 N m short
        of it under 0.005 rad/s and 0.05-0.16 N m between 0.005 and 0.02 rad/s on UR5e's twin, none above
        0.05 rad/s. Without the band, that difference put the friction of the base parameters 3-5
        standard errors from the truth (55 % of them within 2, against 85 % with it).
    design_samples, design_evaluations, design_starts : int
        The excitation design's evaluation times, regressor evaluations and random starts.
    spread : DynamicSpread
        How the as-built twin's inertials and friction are drawn.
    coupling : tuple of tuple of float, shape (n, n), optional
        C, motors by joints (:class:`robotcal.measure.Drive`): a motor that turns several joints (a coupled
        wrist) gives the twin that motor's rotor inertia and friction at its speed (``Iam``, ``fvm``, ``fcm``
        drawn from ``spread``'s armature, viscous and Coulomb ranges, a MuJoCo fixed tendon), and the estimator
        the motor family (:func:`robotcal.model.with_motors`). None or no coupled motor: joint friction only.
    """

    duration: float = 10.0
    harmonics: int = 5
    velocity: float = 1.0
    acceleration: float = 3.0
    sample_rate: float = 1000.0
    noise: float = 0.2
    cutoff: float = 10.0
    decimate: int = 25
    dead_band: float = 0.05
    design_samples: int = 40
    design_evaluations: int = 300
    design_starts: int = 3
    spread: DynamicSpread = field(default_factory=DynamicSpread)
    coupling: tuple[tuple[float, ...], ...] | None = None

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "duration_s": self.duration,
            "harmonics": self.harmonics,
            "velocity_limit_rad_s": self.velocity,
            "acceleration_limit_rad_s2": self.acceleration,
            "sample_rate_hz": self.sample_rate,
            "torque_noise_nm": self.noise,
            "cutoff_hz": self.cutoff,
            "decimate": self.decimate,
            "dead_band_rad_s": self.dead_band,
            "design": {
                "samples": self.design_samples,
                "evaluations": self.design_evaluations,
                "starts": self.design_starts,
            },
            "as_built_spread": self.spread.to_dict(),
        }
        if self.coupling is not None:
            out["coupling"] = [list(r) for r in self.coupling]
        return out


@dataclass(frozen=True, kw_only=True, eq=False)
class DynamicsCase:
    """Outcome of :func:`simulated_dynamics`.

    Attributes
    ----------
    calibration : CalibrationResult
        The fit on the excitation; its hold-out is the held-out trajectory.
    data : TorqueData
        The filtered measured logs, excitation then held-out trajectory (times continued), what was fitted
        and compared.
    held : TorqueData
        The held-out trajectory's filtered measured log.
    design : ExcitationDesign
    held_trajectory : FourierTrajectory
    errors : dict
        Held-out torque RMS per joint of the plain fit (``calibrated``), the physical fit (``physical``) and
        the re-simulated MJCF (``resimulated``), N m and relative to the measured RMS (see :func:`torque_errors`).
    physical : PhysicalFit or None
    validation : dict
        The truth against the estimate (after the fit; validation only).
    plan : DynamicsPlan
    seed : int
    notes : tuple of str
        What was not done and why (a model MuJoCo refused).
    """

    calibration: CalibrationResult
    data: TorqueData
    held: TorqueData
    design: ExcitationDesign
    held_trajectory: FourierTrajectory
    errors: dict[str, dict[str, Any]]
    physical: PhysicalFit | None
    validation: dict[str, Any]
    plan: DynamicsPlan
    seed: int
    notes: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: the plan, the design, the held-out errors, the physical fit's constraints, the validation."""
        out: dict[str, Any] = {
            "simulated": True,
            "seed": self.seed,
            "plan": self.plan.to_dict(),
            "excitation": self.design.to_dict(),
            "held_out_trajectory": self.held_trajectory.to_dict(),
            "held_out_samples": len(self.held),
            "held_out_from_s": float(self.held.time[0]) if self.held.time is not None else None,
            "filter": {
                "type": "butterworth zero-phase (sosfiltfilt), central differences",
                "cutoff_hz": self.plan.cutoff,
                "decimate": self.plan.decimate,
            },  # fmt: skip
            "start": dynamics_start(self.calibration.model),
            **self.errors,
            "validation_against_truth": self.validation,
            "notes": list(self.notes),
        }
        if self.physical is not None:
            ph = self.physical
            out["physical"] = physical_entry(ph, self.errors["physical"])
        return out


def physical_entry(ph: PhysicalFit, errors: dict[str, Any]) -> dict[str, Any]:
    """The ``dynamics.physical`` entry of ``result.json``: held-out ``errors``, what bound, the margin and the values."""
    d = ph.to_dict()
    keep = ("active_constraints", "regularisation", "prior_rule", "margin", "margin_rule", "status", "parameters")
    return {**errors, **{k: d[k] for k in keep}}


def dynamics_start(model: RobotModel) -> dict[str, Any]:
    """The ``dynamics.start`` entry of ``result.json``: the estimator's start, its drive terms by name (SI).

    The inertia family starts at the links' inertials; the friction and motor families at the model's values,
    which a URDF or MJCF gives (its joints' damping, frictionloss, armature and fixed tendons: see
    :mod:`robotcal.io._drive_terms`), else 0.
    """
    given = {
        p.name: float(p.nominal) for f in model.families if f.kind in ("friction", "motor") for p in f.params(model)
    }
    given = {k: v for k, v in given.items() if v}
    rule = "at the model's values (its file's drive terms)" if given else "at 0 (the model gives no friction)"
    return {"inertia": "the model's link inertials", "friction": rule, "values": given}


def torque_errors(model: RobotModel, held: TorqueData, predicted: _Array | None = None) -> dict[str, Any]:
    """Per joint, the RMS of measured minus predicted torque on ``held`` (N m), and relative to the measured RMS.

    ``predicted`` (N, n) defaults to ``model``'s inverse dynamics at the data's states.
    """
    pred = joint_torques(model, held.q, held.qd, held.qdd) if predicted is None else predicted
    rms = np.sqrt(np.mean((held.tau - pred) ** 2, axis=0))
    ref = np.sqrt(np.mean(held.tau**2, axis=0))
    names = list(held.joint_names) or list(model.joint_names)
    return {
        "joints": names,
        "torque_rms": [float(v) for v in rms],
        "relative_rms": [float(v) for v in rms / np.where(ref > 0, ref, 1.0)],
    }


def _regressor(model: RobotModel) -> Any:
    def regressor(q: _Array, qd: _Array, qdd: _Array) -> _Array:
        Y = torque_regressor(model, q, qd, qdd)
        return Y.reshape(-1, Y.shape[-1])

    return regressor


def _simulate(model: RobotModel, traj: Any, plan: DynamicsPlan, seed: int, noise: float) -> SimulatedTorques:
    """``model`` driven along ``traj`` in MuJoCo with its own friction family (viscous, Coulomb, offset, armature)."""
    fr = joint_friction(model)
    assert fr is not None  # with_dynamics
    log = LogFormat(sample_rate=plan.sample_rate, torque_noise=noise)
    return simulate_torques(model, traj, duration=plan.duration, viscous=fr[:, 0], coulomb=fr[:, 1], offset=fr[:, 2],
                            log=log, seed=seed)  # fmt: skip


def _measured(sim: SimulatedTorques, plan: DynamicsPlan) -> TorqueLog:
    """The log's columns as a real log's reader would have them (positions, efforts), filtered."""
    drive = Drive.of(sim.truth.joint_names)
    q, tau = drive.from_log(sim.position, sim.effort)
    raw = TorqueLog(sim.time, q, tau, sim.truth.joint_names, meta={"source": "simulated as-built twin (MuJoCo)"})
    return filter_log(raw, cutoff=plan.cutoff, decimate=plan.decimate, dead_band=plan.dead_band)


def _joined(fit: TorqueData, held: TorqueData) -> TorqueData:
    """The two logs end to end, the second's times continued after the first's (one sample period apart)."""
    assert fit.time is not None and held.time is not None  # filter_log keeps them
    dt = float(np.median(np.diff(fit.time)))
    t = np.r_[fit.time, held.time - held.time[0] + fit.time[-1] + dt]
    cat = lambda a, b: np.vstack([a, b])  # noqa: E731
    return TorqueData(cat(fit.q, held.q), cat(fit.qd, held.qd), cat(fit.qdd, held.qdd), cat(fit.tau, held.tau),
                      time=t, joint_names=fit.joint_names, meta={"parts": ["excitation", "held-out trajectory"]})  # fmt: skip


def _check_plan(plan: DynamicsPlan) -> None:
    for name in ("duration", "velocity", "acceleration", "sample_rate", "cutoff"):
        v = getattr(plan, name)
        if not (np.isfinite(v) and v > 0):
            raise DataError(f"{name}= must be a positive number, got {v!r}")
    if not (np.isfinite(plan.noise) and plan.noise >= 0):
        raise DataError(f"noise= must be a non-negative torque, N m, got {plan.noise!r}")
    if plan.harmonics < 2 or plan.decimate < 1:
        raise DataError(f"harmonics= must be >= 2 and decimate= >= 1, got {plan.harmonics!r}, {plan.decimate!r}")


def _coupled(truth: RobotModel, nominal: RobotModel, plan: DynamicsPlan, seed: int) -> tuple[RobotModel, RobotModel]:
    """With ``plan.coupling``'s coupled motors: the twin with their terms drawn (a generator of its own, so the
    twin's other draws stay those of the uncoupled case) and the estimator with the motor family, at 0; a model
    with its own motor family (an MJCF's tendons) keeps it, its coupling and, in the estimator, its values."""
    C = None if plan.coupling is None else np.array(plan.coupling, dtype=float)
    n = truth.n_joints
    if C is not None and (C.shape != (n, n) or not np.all(np.isfinite(C))):
        raise DataError(f"coupling= must be a finite {n}x{n} matrix (motors by joints), got shape {C.shape}")
    own = file_coupling(nominal, C, "coupling=")
    C = C if own is None else own
    if C is None or not coupled_motors(C):
        return truth, nominal
    rng, sp = np.random.default_rng([int(seed), 1]), plan.spread
    values: dict[str, float] = {}
    for m in coupled_motors(C):
        draws = (rng.uniform(*r) for r in (sp.armature, sp.viscous, sp.coulomb))
        values |= dict(zip((f"Iam{m + 1}", f"fvm{m + 1}", f"fcm{m + 1}"), map(float, draws)))
    drawn = truth.with_parameters(values) if C is own else with_motors(truth, C, values)
    return drawn, with_motors(nominal, C)  # a model's own motor family is kept, at its file's values


def file_coupling(model: RobotModel, C: _Array | None, option: str) -> _Array | None:
    """The coupling of ``model``'s motor family (an MJCF's fixed tendons), which ``C`` (given as ``option``)
    must match on its coupled motors' rows; None when the model has no motor family.

    Raises
    ------
    DataError
        Naming ``option`` and the rows that differ from the model file's tendons.
    """
    fam = next((f for f in model.families if isinstance(f, Motors)), None)
    if fam is None:
        return None
    own: _Array = np.array(fam.coupling, dtype=np.float64)
    rows = coupled_motors(own)
    if C is not None and (coupled_motors(C) != rows or not np.array_equal(C[list(rows)], own[list(rows)])):
        raise DataError(
            f"{option} couples motor(s) {[m + 1 for m in coupled_motors(C)]} as "
            f"{C[list(coupled_motors(C))].tolist()}, the model's motor family (its file's tendons) motor(s) "
            f"{[m + 1 for m in rows]} as {own[list(rows)].tolist()}: give the model's coupling, or a model without it"
        )
    return own


def simulated_dynamics(
    model: RobotModel, *, seed: int = 0, plan: DynamicsPlan = DynamicsPlan(), physical: bool = False
) -> DynamicsCase:
    """Identify the dynamics of ``model``'s simulated as-built twin and validate them (see the module).

    Parameters
    ----------
    model : RobotModel
        The nominal robot; every link needs its inertial (the twin is drawn about it).
    seed : int
        Seeds the twin (``seed``; its coupled motors' terms ``[seed, 1]``), the design's starts (``seed``), the
        held-out trajectory (``seed + 1``) and the two logs' noise (``seed + 2``, ``seed + 3``): same inputs and
        seed, same result.
    plan : DynamicsPlan
    physical : bool
        Also fit physically consistent parameters; the re-simulation then uses them.

    Returns
    -------
    DynamicsCase

    Raises
    ------
    ModelError
        If a link has no inertial.
    DataError
        For a bad plan, naming the field.
    """
    _check_plan(plan)
    truth = as_built_dynamics(model, seed, plan.spread)  # the simulator's only
    nominal = with_dynamics(model)  # the estimator's start: the file's inertials and friction (0 if none)
    truth, nominal = _coupled(truth, nominal, plan, seed)
    groups = "inertia,friction" + (",motor" if any(f.kind == "motor" for f in nominal.families) else "")
    limits = excitation_limits(model, velocity=plan.velocity, acceleration=plan.acceleration)
    design = optimise_excitation(
        _regressor(nominal), limits, duration=plan.duration, harmonics=plan.harmonics, samples=plan.design_samples,
        seed=seed, starts=plan.design_starts, max_evaluations=plan.design_evaluations,
    )  # fmt: skip
    other = random_excitation(limits, base_frequency=1.0 / plan.duration, harmonics=plan.harmonics, seed=seed + 1, fill=True)  # fmt: skip
    sims = [_simulate(truth, tr, plan, seed + 2 + k, plan.noise) for k, tr in enumerate((design.trajectory, other))]
    fit, held = (_measured(s, plan).to_data() for s in sims)
    data = _joined(fit, held)
    c = calibrate(nominal, data, groups, holdout=len(held) / len(data), seed=seed)
    held = data.subset(c.poses.held_out)
    errors = {"calibrated": torque_errors(c.calibrated, held)}
    ph = physical_fit(nominal, data.subset(c.poses.used), c.result) if physical else None
    if ph is not None:
        errors["physical"] = torque_errors(ph.model, held)
    again, notes = _resimulated(ph.model if ph is not None else c.calibrated, other, plan, held)
    if again is not None:
        errors["resimulated"] = again
    validation = _validation(truth, c, sims[1], ph)
    return DynamicsCase(
        calibration=c, data=data, held=held, design=design, held_trajectory=other, errors=errors, physical=ph,
        validation=validation, plan=plan, seed=int(seed), notes=tuple(notes),
    )  # fmt: skip


def simulable_xml(model: RobotModel) -> str:
    """The MJCF text of ``model`` (:func:`robotcal.io.mjcf_string`: its joint friction and armature, a coupled
    motor's tendon; a negative drive term written as 0, an offset left out, with a warning), compiled by MuJoCo.

    Raises
    ------
    ValueError
        With MuJoCo's message, if MuJoCo refuses it (a link that is no rigid body).
    """
    import mujoco

    from robotcal.io import mjcf_string

    xml = mjcf_string(model)
    mujoco.MjModel.from_xml_string(xml)
    return xml


def _resimulated(
    model: RobotModel, traj: Any, plan: DynamicsPlan, held: TorqueData
) -> tuple[dict[str, Any] | None, list[str]]:
    """The identified robot's MJCF simulated again along the held-out trajectory (no noise), filtered as the
    measured log was, against the measured torques at the same times; or None and why not. The MJCF's robot
    is ``model`` with its negative drive terms at 0 (:func:`robotcal.io.nonnegative_drive`); its offsets ``fo``,
    which MJCF cannot hold, are added to the simulated torques as the simulator adds the twin's."""
    import warnings

    from robotcal.core import ModelError, RobotcalWarning, SimulationError
    from robotcal.io import nonnegative_drive

    try:
        with warnings.catch_warnings():  # what the MJCF leaves out is the bundle's note (calibrated.xml)
            warnings.simplefilter("ignore", RobotcalWarning)
            simulable_xml(model)  # the MJCF a user gets; simulate_torques compiles the same spec (build_spec)
        sim = _simulate(nonnegative_drive(model), traj, plan, 0, 0.0)
    except (ValueError, ModelError, SimulationError, DataError) as e:
        return None, [f"the identified robot was not simulated again: {' '.join(str(e).split())}"]
    again = _measured(sim, plan).to_data()
    assert again.time is not None and held.time is not None
    k = np.searchsorted(again.time, held.time - held.time[0] + again.time[0] - 1e-9)  # the same samples
    if len(k) != len(held) or np.any(k >= len(again)):
        return None, ["the re-simulated log does not cover the held-out samples"]
    return torque_errors(model, held, predicted=again.tau[k]), []


def _base_against_truth(truth: RobotModel, c: CalibrationResult) -> dict[str, Any]:
    """Each base parameter's estimate against the truth's value of the combination it stands for, in standard errors."""
    values = dict(zip(dynamic_names(truth), inertial_parameters(truth).tolist()))
    true = base_values(c, values)
    res = c.result
    at = {n: i for i, n in enumerate(res.names)}
    z = {b: (float(res.identified[at[b]]) - v) / float(res.std[at[b]]) for b, v in true.items() if res.std[at[b]] > 0}
    a = np.abs(np.array(list(z.values())))
    return {"truth": true, "z": z, "max_abs_z": float(a.max()) if a.size else 0.0,
            "within_2_std": float(np.mean(a <= 2.0)) if a.size else 1.0}  # fmt: skip


def _validation(
    truth: RobotModel, c: CalibrationResult, sim: SimulatedTorques, ph: PhysicalFit | None
) -> dict[str, Any]:
    """Truth against estimate, after the fit: held-out RMS against the noise-free torques at the exact states,
    the base parameters in standard errors, and the friction coefficients."""
    exact, fitted = sim.truth, c.calibrated
    assert exact.qd is not None and exact.qdd is not None  # the simulator's state
    out: dict[str, Any] = {"note": "the simulated truth, compared after the fit; the estimator never saw it"}
    for label, m in (("calibrated", fitted), ("physical", None if ph is None else ph.model)):
        if m is not None:
            pred = joint_torques(m, exact.q, exact.qd, exact.qdd)
            out[f"{label}_rms_against_noise_free_nm"] = np.sqrt(np.mean((exact.tau - pred) ** 2, axis=0)).tolist()
    out["base_parameters"] = _base_against_truth(truth, c)
    t, f = joint_friction(truth), joint_friction(fitted)
    assert t is not None and f is not None
    for k, name in ((0, "viscous_nm_s_per_rad"), (1, "coulomb_nm"), (3, "armature_kg_m2")):
        out[name] = {"truth": t[:, k].tolist(), "identified": f[:, k].tolist()}
    if any(fam.kind == "motor" for fam in truth.families):
        tv, fv = ({p.name: p.nominal for p in m.family("motor").params(m)} for m in (truth, fitted))
        out["motor_terms"] = {"truth": tv, "identified": {k: fv[k] for k in tv}}
    return out

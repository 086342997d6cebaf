"""Joint-torque logs from the multibody simulation: an arm driven along a trajectory in MuJoCo.

The arm is built from the model (:func:`robotcal.io.build_spec`: its link masses and inertias, the
rotor inertia ``servo.armature`` on every joint) with joint friction: viscous damping (MuJoCo
``damping``, N m s/rad) and Coulomb friction (``frictionloss``, N m; MuJoCo's dry friction is a soft
constraint, so it is sign(qd) smoothed over a small speed). A tracking controller drives it: the
position servos of ``build_spec`` (stiffness ``servo.kp``, damping ratio ``servo.dampratio``) plus a
feed-forward torque, the inverse dynamics of the commanded motion (``mj_inverse``) plus the servo
damping at the commanded velocity (so that the servos damp the velocity error). The arm rests at
the trajectory's start for ``rest[0]`` s, follows it for ``duration`` s, and rests ``rest[1]`` s at its end.

What is recorded is the simulator's state, never the command: at each sample, before the step,
``qpos`` and ``qvel``; after it, ``qacc`` and the joint torque the drives applied,
``qfrc_actuator + qfrc_applied``, which balances the rigid-body dynamics, the armature and the
friction (``M qacc + c + g + armature qacc + damping qd + friction = tau``). Integration is explicit
Euler (damping included explicitly), so ``qacc`` is exactly the change of ``qvel`` per step.

:class:`LogFormat` says what the log looks like: the sample rate (the physics step divides its
period), timestamp jitter, gaussian torque noise, and a :class:`~robotcal.measure.Drive` (motor-side
positions with reduction ratios, a coupling matrix, currents with drive gains, sign flips, zero
offsets) that turns the joint values into the logged columns.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robotcal.core import DataError, MissingExtraError, ModelError, SimulationError
from robotcal.io import ServoSettings, build_spec, motor_tendons, write_torque_log
from robotcal.measure import Drive, TorqueLog
from robotcal.model import INERTIA_FIELDS, RobotModel, joint_friction, standard_parameters, with_dynamics

try:
    import mujoco
except ImportError as _e:  # the [sim] extra
    raise MissingExtraError("mujoco", str(_e)) from None

MAX_TORQUE_STEPS = 2_000_000
"""Most physics steps of one :func:`simulate_torques` (400 s at 5 kHz)."""


class Trajectory(Protocol):
    """What :func:`simulate_torques` drives: ``evaluate(t) -> (q, qd, qdd)``, each (len(t), n), SI."""

    @property
    def n_joints(self) -> int: ...

    def evaluate(self, t: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]: ...

    def to_dict(self) -> dict[str, Any]: ...


@dataclass(frozen=True, kw_only=True)
class LogFormat:
    """What a simulated torque log looks like.

    Attributes
    ----------
    sample_rate : float
        Hz (5000 for a drive's own log, about 100 for a PC's).
    jitter : float
        s: each timestamp is late by a uniform draw in [0, jitter], then kept non-decreasing
        (a PC stamping a drive's samples); the samples themselves are evenly spaced.
    torque_noise : float or sequence of float
        Standard deviation of gaussian noise on each joint torque, N m, before the drive's conversion.
    drive : Drive, optional
        Ratios, coupling, gains (currents), signs and offsets of the logged columns; None: joint
        positions and torques as they are.
    rest : tuple of float
        s at rest before and after the trajectory.
    """

    sample_rate: float = 1000.0
    jitter: float = 0.0
    torque_noise: float | tuple[float, ...] = 0.0
    drive: Drive | None = None
    rest: tuple[float, float] = (0.0, 0.0)

    def to_dict(self) -> dict[str, Any]:
        noise = self.torque_noise
        return {
            "sample_rate_hz": float(self.sample_rate),
            "jitter_s": float(self.jitter),
            "torque_noise_nm": list(noise) if isinstance(noise, tuple) else float(noise),
            "drive": None if self.drive is None else self.drive.to_dict(),
            "rest_s": list(self.rest),
        }


@dataclass(frozen=True, eq=False, kw_only=True)
class SimulatedTorques:
    """A simulated torque log: the truth, and the columns a real log would hold.

    Attributes
    ----------
    truth : TorqueLog
        The simulator's state at each sample (q, qd, qdd exact, tau without noise), model zero, even times.
    time : ndarray, shape (N,)
        The log's timestamps, s (jittered when asked).
    position, effort : ndarray, shape (N, n)
        The logged positions (motor side through the drive) and efforts (torques with noise, or currents).
    meta : dict
    """

    truth: TorqueLog
    time: NDArray[np.float64]
    position: NDArray[np.float64]
    effort: NDArray[np.float64]
    meta: dict[str, Any] = field(default_factory=dict)

    def write(self, path: str | Path) -> Path:
        """Write the log as CSV (:func:`robotcal.io.write_torque_log`)."""
        currents = bool(self.meta["log"]["drive"] and self.meta["log"]["drive"]["gains_nm_per_a"] is not None)
        return write_torque_log(
            path, self.time, self.position, self.effort, self.truth.joint_names, currents=currents, meta=self.meta
        )


def _check_model(model: RobotModel) -> None:
    missing = [j.name for j in model.joints if j.inertial is None]
    if missing:
        raise ModelError(
            f"model {model.name!r} has no inertial (mass, centre of mass, inertia) for joint "
            f"{', '.join(map(repr, missing))}: torques cannot be simulated without every link's mass properties"
        )
    if any(j.mimic is not None for j in model.joints):
        raise ModelError(f"model {model.name!r} has mimic joints: torque logs are simulated for serial chains only")


def _steps(fmt: LogFormat, duration: float) -> tuple[float, int, int]:
    """(physics step, steps per sample, samples) of a log: the step is the largest <= 1 ms dividing the period."""
    for name, v in (("sample_rate", fmt.sample_rate), ("duration", duration)):
        if not (np.isfinite(v) and v > 0):
            raise DataError(f"{name}= must be a positive number, got {v!r}")
    if not (np.isfinite(fmt.jitter) and fmt.jitter >= 0) or any(not (np.isfinite(r) and r >= 0) for r in fmt.rest):
        raise DataError(f"jitter= and rest= must be non-negative seconds, got {fmt.jitter!r}, {fmt.rest!r}")
    period = 1.0 / float(fmt.sample_rate)
    every = max(1, int(np.ceil(period / 1e-3 - 1e-9)))
    total = float(duration) + float(sum(fmt.rest))
    samples = int(round(total / period)) + 1
    if (samples - 1) * every > MAX_TORQUE_STEPS:
        raise DataError(f"{total:g} s at {fmt.sample_rate:g} Hz needs more than {MAX_TORQUE_STEPS:.0e} physics steps")
    return period / every, every, samples


def _check_limits(model: RobotModel, traj: Trajectory, duration: float, period: float) -> None:
    """Refuse a trajectory that leaves a joint's position limits at some sample of the log, naming the joint and the time."""
    t = np.arange(int(np.floor(duration / period)) + 1) * period
    q = traj.evaluate(t)[0]
    lim = model.joint_limits
    out = (q < lim[:, 0]) | (q > lim[:, 1])
    if out.any():
        k, j = (int(v) for v in np.argwhere(out)[0])
        name = model.joint_names[j]
        raise DataError(
            f"the trajectory leaves joint {name!r}'s limits [{lim[j, 0]:.6g}, {lim[j, 1]:.6g}] at t = {t[k]:.4f} s "
            f"(q = {q[k, j]:.6g}); design it within the model's limits (robotcal excite does)"
        )


def _compile(model: RobotModel, dt: float, servo: ServoSettings, viscous, coulomb) -> mujoco.MjModel:
    try:
        m = build_spec(model, timestep=dt, servo=servo).compile()
    except ValueError as e:
        raise SimulationError(f"cannot build MuJoCo model of {model.name!r}: {e}") from None
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_EULERDAMP  # explicit damping: qacc is the step's acceleration
    m.dof_damping[:] = viscous
    m.dof_frictionloss[:] = coulomb
    return m


def _commands(traj: Trajectory, t: NDArray[np.float64], start: float, duration: float):
    """Commanded q, qd, qdd at times t of the log: at rest before ``start`` and after ``start + duration``."""
    tau = np.clip(t - start, 0.0, duration)
    q, qd, qdd = traj.evaluate(tau)
    moving = ((t >= start) & (t <= start + duration))[:, None]
    return q, qd * moving, qdd * moving


def _run(m, traj: Trajectory, every: int, samples: int, start: float, duration: float) -> dict[str, NDArray]:
    """Drive the arm; the state (q, qd before each sampled step, qdd and tau after it) at every sample."""
    d, ff = mujoco.MjData(m), mujoco.MjData(m)
    n = m.nv
    out = {k: np.empty((samples, n)) for k in ("q", "qd", "qdd", "tau")}
    dt, kv = m.opt.timestep, -m.actuator_biasprm[:, 2].copy()
    n_steps = (samples - 1) * every + 1
    chunk = 200 * every
    for begin in range(0, n_steps, chunk):
        steps = np.arange(begin, min(begin + chunk, n_steps))
        qc, qdc, qddc = _commands(traj, steps * dt, start, duration)
        if begin == 0:
            d.qpos[:] = qc[0]
            mujoco.mj_forward(m, d)
        for k, step in enumerate(steps):
            ff.qpos[:], ff.qvel[:], ff.qacc[:] = qc[k], qdc[k], qddc[k]
            mujoco.mj_inverse(m, ff)  # the feed-forward: inverse dynamics of the command
            d.qfrc_applied[:] = ff.qfrc_inverse + kv * qdc[k]  # the servo damps the velocity error, not qd
            d.ctrl[:] = qc[k]
            if step % every == 0:
                s = step // every
                out["q"][s], out["qd"][s] = d.qpos, d.qvel
            mujoco.mj_step(m, d)
            if step % every == 0:
                out["qdd"][s], out["tau"][s] = d.qacc, d.qfrc_actuator + d.qfrc_applied
                if not np.all(np.isfinite(d.qacc)) or d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number:
                    raise SimulationError(  # MuJoCo resets an unstable state and goes on: refuse, not log it
                        f"the torque simulation became unstable at t = {step * dt:.4f} s (a light link whose joint "
                        "has no rotor inertia, Ia = 0, is a usual cause: give its armature)"
                    )
    return out


def _friction(n: int, viscous: ArrayLike, coulomb: ArrayLike, offset: ArrayLike) -> list[NDArray[np.float64]]:
    """The friction options, one per joint (checked)."""
    fric = [np.broadcast_to(np.asarray(v, dtype=float), (n,)) for v in (viscous, coulomb, offset)]
    if any(not np.all(np.isfinite(f) & (f >= 0)) for f in fric[:2]) or not np.all(np.isfinite(fric[2])):
        raise DataError(
            "viscous= and coulomb= friction must be non-negative and offset= finite, one value or one per joint"
        )
    return fric


def simulate_torques(
    model: RobotModel,
    trajectory: Trajectory,
    *,
    duration: float,
    viscous: ArrayLike = 0.0,
    coulomb: ArrayLike = 0.0,
    offset: ArrayLike = 0.0,
    log: LogFormat = LogFormat(),
    servo: ServoSettings = ServoSettings(),
    seed: int = 0,
) -> SimulatedTorques:
    """Drive ``model`` along ``trajectory`` in MuJoCo and log its joint torques (see the module).

    Parameters
    ----------
    model : RobotModel
        The arm to simulate (a study's as-built arm); every link needs its inertial.
    trajectory : Trajectory
        Commanded motion, e.g. a :class:`robotcal.design.FourierTrajectory`; evaluated over [0, duration].
    duration : float
        s of motion, between the rests of ``log.rest``.
    viscous, coulomb : float or array_like, shape (n,)
        Joint friction: N m s/rad and N m (the simulated truth, stated in the meta).
    offset : float or array_like, shape (n,)
        A constant load torque per joint, N m (``fo``; no MuJoCo attribute): added to the logged torques.
    log : LogFormat
        Sample rate, jitter, noise, drive and rests of the log.
    servo : ServoSettings
        Tracking servos and the armature (rotor inertia, kg m^2) of every joint.
    seed : int
        Seeds the torque noise and the jitter.

    Raises
    ------
    ModelError
        If a link has no inertial, or the model has mimic joints.
    DataError
        For bad options (naming them), or a trajectory of the wrong joints or beyond its position limits.
    """
    _check_model(model)
    n = model.n_joints
    if trajectory.n_joints != n:
        raise DataError(f"trajectory has {trajectory.n_joints} joints, model {model.name!r} has {n}")
    fric = _friction(n, viscous, coulomb, offset)
    dt, every, samples = _steps(log, duration)
    _check_limits(model, trajectory, float(duration), every * dt)
    m = _compile(model, dt, servo, fric[0], fric[1])
    state = _run(m, trajectory, every, samples, float(log.rest[0]), float(duration))
    state["tau"] = state["tau"] + fric[2]  # a constant load the drives overcome: the motion is the same
    time, rng = np.arange(samples, dtype=float) * (every * dt), np.random.default_rng(seed)
    truth = TorqueLog(time, state["q"], state["tau"], model.joint_names, qd=state["qd"], qdd=state["qdd"])
    noise = np.broadcast_to(np.asarray(log.torque_noise, dtype=float), (n,))
    tau = state["tau"] + rng.standard_normal((samples, n)) * noise
    drive = log.drive or Drive.of(model.joint_names)
    position, effort = drive.to_log(state["q"], tau)
    jitter = rng.uniform(0.0, float(log.jitter), samples) if log.jitter else 0.0
    stamps: NDArray[np.float64] = np.maximum.accumulate(time + jitter)
    meta = _meta(model, trajectory, duration, dt, fric, servo, log, seed)
    return SimulatedTorques(truth=truth.take(np.arange(samples), **meta), time=stamps, position=position, effort=effort, meta=meta)  # fmt: skip


def _armature(model: RobotModel) -> dict[str, Any]:
    """The joints' rotor inertia when the model's friction family gives it (``Ia``, build_spec's, not the servo's)."""
    fr = joint_friction(model)
    return {} if fr is None else {"armature_kg_m2": fr[:, 3].tolist(), "armature_from": "the model's friction family"}


def _meta(model, trajectory, duration, dt, fric, servo, log, seed) -> dict[str, Any]:
    return {
        "robot": model.name,
        "source": "mujoco",
        "mujoco_version": mujoco.__version__,
        "timestep_s": dt,
        "duration_s": float(duration),
        "trajectory": trajectory.to_dict(),
        "friction": {"viscous_nm_s_per_rad": fric[0].tolist(), "coulomb_nm": fric[1].tolist()}
        | ({"offset_nm": fric[2].tolist()} if np.any(fric[2]) else {})
        | ({"coupled_motors": motor_tendons(model)} if motor_tendons(model) else {})  # MuJoCo fixed tendons
        | _armature(model),
        "servo": servo.to_dict(),
        "controller": "position servos plus inverse-dynamics feed-forward of the command",
        "log": log.to_dict(),
        "seed": int(seed),
    }


@dataclass(frozen=True, kw_only=True)
class DynamicSpread:
    """How an as-built arm's inertials and friction differ from the nominal ones (:func:`as_built_dynamics`).

    Attributes
    ----------
    mass : float
        Each link's mass is nominal times a uniform draw in [1 - mass, 1 + mass].
    com : float
        Each centre-of-mass coordinate moves by N(0, com), m.
    inertia : float
        Each link's inertia about its centre is nominal times a uniform draw in [1 - inertia, 1 + inertia]
        (one factor per link: a rigid body's still).
    viscous, coulomb, armature : tuple of float
        Uniform ranges of each joint's viscous friction (N m s/rad), Coulomb friction (N m) and rotor
        inertia (kg m^2). The offset ``fo`` is 0: MuJoCo has no joint attribute for it.
    """

    mass: float = 0.2
    com: float = 0.01
    inertia: float = 0.2
    viscous: tuple[float, float] = (0.2, 1.0)
    coulomb: tuple[float, float] = (0.1, 0.5)
    armature: tuple[float, float] = (0.01, 0.1)

    def to_dict(self) -> dict[str, Any]:
        return {
            "mass_relative": self.mass,
            "com_std_m": self.com,
            "inertia_relative": self.inertia,
            "viscous_nm_s_per_rad": list(self.viscous),
            "coulomb_nm": list(self.coulomb),
            "armature_kg_m2": list(self.armature),
        }


def as_built_dynamics(model: RobotModel, seed: int, spread: DynamicSpread = DynamicSpread()) -> RobotModel:
    """A seeded as-built arm for a dynamics study: ``model`` with its dynamic families, every link's
    inertial and every joint's friction drawn about the nominal (see :class:`DynamicSpread`).

    The draws are, per link in order: mass factor, centre offset (3), inertia factor, viscous,
    Coulomb, armature. The result is the simulated truth: give the estimator the nominal model.

    Raises
    ------
    ModelError
        If a link has no inertial (nothing to draw about), naming it.
    """
    _check_model(model)
    rng = np.random.default_rng(seed)
    values: dict[str, float] = {}
    for i, j in enumerate(model.joints, start=1):
        x = j.inertial
        assert x is not None  # _check_model
        m = x.mass * rng.uniform(1 - spread.mass, 1 + spread.mass)
        c = np.asarray(x.com) + rng.normal(0.0, spread.com, 3)
        six = np.asarray(x.inertia) * rng.uniform(1 - spread.inertia, 1 + spread.inertia)
        values |= dict(zip([f"{f}{i}" for f in INERTIA_FIELDS], standard_parameters(m, c, six).tolist()))
        fv, fc, ia = (rng.uniform(*r) for r in (spread.viscous, spread.coulomb, spread.armature))
        values |= {f"fv{i}": float(fv), f"fc{i}": float(fc), f"fo{i}": 0.0, f"Ia{i}": float(ia)}
    return with_dynamics(model).with_parameters(values)

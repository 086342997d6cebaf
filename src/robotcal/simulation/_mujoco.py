"""Measurement by multibody simulation (the paper's Step 2), with MuJoCo.

The simulated robot is built from a :class:`~robotcal.model._robot.RobotModel` through
:class:`mujoco.MjSpec`, so the simulated arm and the model share one description: one body per
link whose frame *is* the link's DH frame, a hinge (or slide) per joint, the link's mass and
inertia, gravity on and contacts off, and a site at the tool point. Each joint is driven by a
position servo (stiffness ``kp``, critically damped about the zero pose), so it lags its command
under gravity and inertia as a real servo does.

Recorded joint values are the simulator's ``qpos`` and recorded positions are the tool site's
world position computed from that same state (``mj_step`` leaves positions one step behind, so
the kinematics are recomputed before each sample, or read through MuJoCo sensors, which copy
them from the state the next step starts from); the commands are kept only to report the
tracking error. The physics is stepped in chunks through ``mujoco.rollout``
(:mod:`robotcal.simulation._stepping`), bit for bit one ``mj_step`` after another.

An elastic arm (a model with the compliance family, :class:`~robotcal.kinematics.Compliance`)
has a link-side spring joint after each compliant joint (:func:`~robotcal.io.build_spec`): the
servo drives the motor side and the recorded reading is the motor side's ``qpos``, while the link
settles where its spring carries the gravity load; its servos never compensate gravity.

Encoder gains: the MuJoCo joint is the physical one, and the bodies carry the row offsets, so
``qpos = (1 + k) q`` for the encoder reading ``q`` of a joint with gain k. The simulator reports
readings, ``q = qpos / (1 + k)``, and its servos track commands given in reading units (their
target is ``qpos = (1 + k) command``), as a controller closing its loop on the encoder does. A
mimic follower's ``qpos`` follows its leader's ``qpos`` (the corrected value).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robotcal.core import DataError, MissingExtraError, SimulationError, joint_unit
from robotcal.io import ServoSettings, build_spec
from robotcal.kinematics import joint_values
from robotcal.measure import Measurements
from robotcal.model import RobotModel
from robotcal.simulation._stepping import RUN_CHUNK_STEPS, SETTLE_CHUNK_STEPS, Stepper

try:
    import mujoco
except ImportError as _e:  # the [sim] extra
    raise MissingExtraError("mujoco", str(_e)) from None

_INERTIA_SAMPLES, _INERTIA_SAMPLE_SEED = 256, 0  # configurations the servo gains are scaled over

DEFAULT_SETTLE_TIME = 5.0
"""Longest wait for a pose to settle, s."""
MAX_SIMULATION_STEPS = 10_000_000
"""Most physics steps one :meth:`Simulator.run` takes (10,000 s at 1 ms); a longer request is refused."""


def _positive(value: Any, name: str, unit: str, *, zero: bool = False) -> float:
    """``value`` as a float, refusing non-numbers, NaN, infinities and values <= 0 (< 0 with ``zero``)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise DataError(f"{name}= must be a number of {unit}, got {value!r}") from None
    if isinstance(value, bool) or not np.isfinite(v) or v < 0 or (v == 0 and not zero):
        raise DataError(
            f"{name}= must be a finite {'non-negative' if zero else 'positive'} number of {unit}, got {value!r}"
        )
    return v


class SettleError(SimulationError):
    """A pose did not settle: which pose, which joint was still moving, and how fast.

    Attributes
    ----------
    pose : int
        Index of the pose in the array given to :meth:`Simulator.settle` (0-based).
    joint : str
        The joint moving fastest when the wait ran out.
    speed : float
        Its speed, rad/s or m/s.
    offset : float
        Its distance from the commanded value, rad or m.
    settle_time : float
        The wait, s.
    detail : str
        The message without the pose and without the advice (for callers that phrase those).
    gravity_compensation : bool
        Whether the simulator's servos compensated gravity (else turning it on is advice).
    count : int
        How many poses were given.
    command : tuple of float
        The pose's commanded joint values, rad or m.
    kind : str
        What the pose was for: ``"point"`` (a pose given to :meth:`Simulator.settle`), or, from
        :func:`robotcal.simulation.study`, ``"plane"`` or ``"distance"`` (a pose the study chose).
    """

    def __init__(
        self,
        message: str,
        *,
        pose: int,
        joint: str,
        speed: float,
        offset: float,
        settle_time: float,
        detail: str = "",
        gravity_compensation: bool = False,
        count: int = 0,
        command: tuple[float, ...] = (),
    ):
        super().__init__(message)
        self.pose, self.joint, self.speed, self.offset, self.settle_time = pose, joint, speed, offset, settle_time
        self.detail = detail or message
        self.gravity_compensation, self.kind = gravity_compensation, "point"
        self.count, self.command = count, tuple(command)


@dataclass(frozen=True)
class SineTrajectory:
    r"""Joint trajectory :math:`q_i(t) = o_i + A_i \sin(\omega_i t + \varphi_i)`.

    Attributes
    ----------
    amplitude : ndarray, shape (n,)
        A_i, rad (or m).
    frequency : ndarray, shape (n,)
        omega_i, rad/s.
    phase : ndarray, shape (n,)
        phi_i, rad.
    offset : ndarray, shape (n,)
        o_i, rad (or m).
    """

    amplitude: NDArray[np.float64]
    frequency: NDArray[np.float64]
    phase: NDArray[np.float64]
    offset: NDArray[np.float64]

    def __post_init__(self) -> None:
        arrs = [
            np.atleast_1d(np.asarray(getattr(self, f), dtype=float))
            for f in ("amplitude", "frequency", "phase", "offset")
        ]
        n = max(a.size for a in arrs)
        for name, a in zip(("amplitude", "frequency", "phase", "offset"), arrs):
            if a.size not in (1, n) or not np.all(np.isfinite(a)):
                raise DataError(f"sine trajectory: {name} must be finite with 1 or {n} entries")
            object.__setattr__(self, name, np.broadcast_to(a, (n,)).copy())

    @classmethod
    def paper(cls, n: int) -> SineTrajectory:
        """The paper's trajectory: every joint follows sin(t)."""
        return cls(np.ones(n), np.ones(n), np.zeros(n), np.zeros(n))

    @classmethod
    def heldout(cls, n: int) -> SineTrajectory:
        """The demo's held-out validation trajectory for n joints: no joint shares another's motion.

        Amplitudes 0.6-1.2 rad, frequencies 0.6-1.5 rad/s and phases 0.7 i rad are spread with
        golden-ratio steps, so no two joints move alike; joint 4 (an elbow on 7-DoF arms) is
        offset by 0.8 rad to stay bent.
        """
        i = np.arange(n, dtype=float)
        amplitude = 0.6 + 0.6 * ((i * 0.618034 + 0.5) % 1.0)
        frequency = 0.6 + 0.9 * ((i * 0.381966 + 0.1) % 1.0)
        offset = np.where(i == 3, 0.8, 0.0)
        return cls(amplitude, frequency, 0.7 * i, offset)

    @property
    def n_joints(self) -> int:
        return int(self.amplitude.size)

    def __call__(self, t: ArrayLike) -> NDArray[np.float64]:
        """Joint commands, shape (len(t), n), at times ``t`` (s)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))[:, None]
        return self.offset + self.amplitude * np.sin(self.frequency * t + self.phase)

    def to_dict(self) -> dict[str, list[float]]:
        return {k: getattr(self, k).tolist() for k in ("amplitude", "frequency", "phase", "offset")}


def _our_names(model: RobotModel, message: str) -> str:
    """MuJoCo's message with its body names ``link{i}`` replaced by the model's joint and link names."""
    import re

    def name(mt: re.Match) -> str:
        i = int(mt.group(1))
        if not 1 <= i <= len(model.joints):
            return mt.group(0)
        j = model.joints[i - 1]
        return f"link {j.link!r} (moved by joint {j.name!r})" if j.link else f"the link of joint {j.name!r}"

    return re.sub(r"'link(\d+)'", name, " ".join(message.split()))


_SENSORS = ("robotcal_reading1",)  # the first of the sensors _add_sensors adds (its names)


def _add_sensors(spec: mujoco.MjSpec, model: RobotModel) -> None:
    """Sensors of what a recording reads from the state: each independent joint's ``qpos`` (its motor side),
    then the tool site's position and its x, y and z axes; MuJoCo copies them from the state it steps from."""
    S, site = mujoco.mjtSensor, mujoco.mjtObj.mjOBJ_SITE
    for i, j in enumerate(model.independent_joints, start=1):
        spec.add_sensor(
            name=f"robotcal_reading{i}", type=S.mjSENS_JOINTPOS, objtype=mujoco.mjtObj.mjOBJ_JOINT, objname=j.name
        )
    for kind in (S.mjSENS_FRAMEPOS, S.mjSENS_FRAMEXAXIS, S.mjSENS_FRAMEYAXIS, S.mjSENS_FRAMEZAXIS):
        spec.add_sensor(name=f"robotcal_tool_{kind.name[12:].lower()}", type=kind, objtype=site, objname="tool")


class Simulator:
    """A simulated robot: the compiled MuJoCo model of a description, and its state.

    Parameters
    ----------
    model : RobotModel
        The robot to simulate (the truth of a simulation study).
    timestep : float
        Physics step, s (1 ms or finer).
    servo : ServoSettings
        Servo gains (scaled to each joint's load, see :class:`ServoSettings`).
    settle_time : float
        Longest wait per pose in :meth:`settle`, s.

    Attributes
    ----------
    kp, kv : ndarray, shape (n,)
        The servo stiffness (N m/rad or N/m) and damping (N m s/rad or N s/m) of each joint.
    joint_inertia : ndarray, shape (n,)
        The largest diagonal entry of the joint-space inertia matrix seen for each joint,
        kg m^2 (or kg), which the gains are scaled to.
    elastic : bool
        Whether the arm has link-side spring joints (the model's compliance family).
    """

    def __init__(
        self,
        model: RobotModel,
        *,
        timestep: float = 1e-3,
        servo: ServoSettings = ServoSettings(),
        settle_time: float = DEFAULT_SETTLE_TIME,
    ):
        if not (0 < timestep <= 1e-3):
            raise SimulationError(f"physics step must be in (0, 1 ms], got {timestep} s")
        self.settle_time = _positive(settle_time, "settle_time", "s")
        self.robot = model
        self.servo = servo
        self._ind = np.array([i for i, j in enumerate(model.joints) if j.mimic is None])  # qpos of q's columns
        self._mimic = len(self._ind) < len(model.joints)
        self._enc = 1.0 + model.encoder_gains  # qpos per reading, shape (n,)
        self._gained = bool(np.any(self._enc != 1.0))
        self.mj_model = self._compile(timestep, servo.gravity_compensation is True)
        self.mj_data = mujoco.MjData(self.mj_model)
        self._rows = np.array([self.mj_model.joint(j.name).qposadr[0] for j in model.joints])  # motor sides
        self._ind, self.elastic = self._rows[self._ind], len(self._rows) < self.mj_model.nq  # spring joints too
        kp, kv, raised = self._load_scaled_gains()
        auto = servo.gravity_compensation is None
        self.gravity_compensation = bool(raised.any()) if auto else bool(servo.gravity_compensation)
        self.gravity_compensation &= not self.elastic  # the springs carry the links' weight (the encoder is motor-side)
        if auto and self.gravity_compensation:  # a heavy arm: compensate gravity, as its controller would
            self.mj_model = self._compile(timestep, True)
            self.mj_data = mujoco.MjData(self.mj_model)
        m = self.mj_model
        m.actuator_gainprm[:, 0] = kp
        m.actuator_biasprm[:, 1] = -kp
        m.actuator_biasprm[:, 2] = -kv
        m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_SENSOR  # on only while a trajectory records through them
        self.kp, self.kv = kp, kv
        self._site = mujoco.mj_name2id(self.mj_model, mujoco.mjtObj.mjOBJ_SITE, "tool")
        self._sensors = int(m.sensor(_SENSORS[0]).adr[0])  # readings, tool position and axes: len(_ind) + 12 values
        self._bodies = [
            mujoco.mj_name2id(self.mj_model, mujoco.mjtObj.mjOBJ_BODY, f"link{i}")
            for i in range(1, len(model.joints) + 1)
        ]

    def _qpos(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """Every joint's qpos (mimic followers included) from readings ``q`` (n,) or (N, n)."""
        return joint_values(self.robot, q) if self._mimic or self._gained else q

    def _target(self, command: NDArray[np.float64]) -> NDArray[np.float64]:
        """Servo targets (qpos of the independent joints) of commands in reading units."""
        return command * self._enc if self._gained else command

    def _reading(self, qpos: NDArray[np.float64]) -> NDArray[np.float64]:
        """Encoder readings of the independent joints' ``qpos`` (n,)."""
        return qpos / self._enc if self._gained else qpos

    def _compile(self, timestep: float, gravcomp: bool) -> mujoco.MjModel:
        model = self.robot
        try:
            spec = build_spec(model, timestep=timestep, servo=self.servo)
            if gravcomp and len(spec.joints) > len(model.joints):
                raise SimulationError(
                    f"{model.name!r} has elastic joints (the compliance family): gravity compensation would lift "
                    "the links' weight off their springs; leave it off: gravity_compensation=False, or None (auto: off on an "
                    "elastic arm)"
                )
            if gravcomp:  # every link's weight is carried by its joints' actuators, exactly, at every state
                for i in range(1, len(model.joints) + 1):
                    spec.body(f"link{i}").gravcomp = 1.0
            _add_sensors(spec, model)
            m = spec.compile()
            # static poses under servo control: MuJoCo's dry friction (a soft constraint) creeps for seconds
            # where it should stick, and no pose would settle; the file's damping and armature stay
            m.dof_frictionloss[:] = 0.0
            return m
        except ValueError as e:  # MuJoCo reports compile problems as ValueError
            raise SimulationError(f"cannot build MuJoCo model of {model.name!r}: {_our_names(model, str(e))}") from None

    def _load_scaled_gains(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
        """Servo stiffness and damping raised to the bandwidth for each joint's largest load (see ServoSettings).

        Returns kp (n,), kv (n,) and which joints' stiffness was raised above ``servo.kp``.
        """
        m, d, sv = self.mj_model, self.mj_data, self.servo
        n = self.robot.n_joints
        lim = self.robot.sampling_limits
        rng = np.random.default_rng(_INERTIA_SAMPLE_SEED)
        qs = np.vstack([np.zeros(n), rng.uniform(lim[:, 0], lim[:, 1], size=(_INERTIA_SAMPLES, n))])
        M = np.zeros((m.nv, m.nv))
        diag = np.zeros((len(qs), n))
        for k, q in enumerate(self._qpos(qs)):  # a few hundred inertia evaluations, once per simulator
            d.qpos[self._rows] = q
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            mujoco.mj_crb(m, d)
            mujoco.mj_fullM(m, d, M)
            diag[k] = np.diag(M)[self._ind]
        mujoco.mj_resetData(m, d)
        self.joint_inertia = diag.max(axis=0)
        omega = 2.0 * np.pi * sv.bandwidth
        kp = np.maximum(sv.kp, omega**2 * self.joint_inertia)
        raised = kp > sv.kp
        kv = -m.actuator_biasprm[:, 2].copy()  # MuJoCo's kv from dampratio at the zero pose
        kv[raised] = 2.0 * sv.dampratio * np.sqrt(kp[raised] * self.joint_inertia[raised])
        # at its largest inertia a joint's motion decays at kv / (2 M): at least a quarter of the bandwidth
        kv = np.maximum(kv, 2.0 * self.joint_inertia * sv.dampratio * omega / 4.0)
        return kp, kv, raised

    def _servo_meta(self) -> dict[str, Any]:
        return {
            **self.servo.to_dict(),
            "gravity_compensation": self.gravity_compensation,
            "dry_friction": "left out (frictionloss 0): a static pose is measured, which dry friction's soft "
            "constraint would not let settle",
            "kp": self.kp.tolist(),
            "kv": self.kv.tolist(),
        }

    @property
    def timestep(self) -> float:
        return float(self.mj_model.opt.timestep)

    def frames_at(self, q: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Kinematics only: tool site and link frames from MuJoCo at joint values ``q``.

        Parameters
        ----------
        q : array_like, shape (N, n)
            Independent joint values; mimic followers are set from their leaders.

        Returns
        -------
        tool : ndarray, shape (N, 4, 4)
            World frame of the tool site.
        links : ndarray, shape (N, len(model.joints), 4, 4)
            World frames of the link bodies.
        """
        q = np.atleast_2d(np.asarray(q, dtype=float))
        m, d = self.mj_model, self.mj_data
        N, n = q.shape[0], len(self._bodies)
        tool = np.tile(np.eye(4), (N, 1, 1))
        links = np.tile(np.eye(4), (N, n, 1, 1))
        qpos = self._qpos(q)  # mimic followers expanded once, not per pose
        d.qpos[:] = 0.0  # an elastic arm's springs at rest: the frames of the joint values q
        for k in range(N):  # MuJoCo evaluates one state at a time
            d.qpos[self._rows] = qpos[k]
            mujoco.mj_kinematics(m, d)
            tool[k, :3, :3] = d.site_xmat[self._site].reshape(3, 3)
            tool[k, :3, 3] = d.site_xpos[self._site]
            links[k, :, :3, :3] = d.xmat[self._bodies].reshape(n, 3, 3)
            links[k, :, :3, 3] = d.xpos[self._bodies]
        return tool, links

    def _reset(self, q0: NDArray[np.float64]) -> None:
        m, d = self.mj_model, self.mj_data
        mujoco.mj_resetData(m, d)
        d.qpos[self._rows] = self._qpos(q0)
        d.qvel[:] = 0.0
        d.ctrl[:] = self._target(q0)
        mujoco.mj_forward(m, d)

    def _sample(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        m, d = self.mj_model, self.mj_data
        if self._mimic:  # record the state with the followers exactly on their mimic law (the equality is soft)
            qpos = d.qpos.copy()
            d.qpos[self._rows] = self._qpos(self._reading(qpos[self._ind]))
            mujoco.mj_kinematics(m, d)
            out = (
                self._reading(d.qpos[self._ind]),
                d.site_xpos[self._site].copy(),
                d.site_xmat[self._site].reshape(3, 3).copy(),
            )
            d.qpos[:] = qpos
            return out
        mujoco.mj_kinematics(m, d)  # positions of the current qpos, not of the previous step
        return (
            self._reading(d.qpos[self._ind]),
            d.site_xpos[self._site].copy(),
            d.site_xmat[self._site].reshape(3, 3).copy(),
        )

    def _unstable(self, t: float) -> SimulationError:
        """The error for a state that diverged at time ``t`` (s): MuJoCo has reset it, and it is not recorded."""
        j = int(np.argmax(self.kp))
        joint = self.robot.independent_joints[j]
        return SimulationError(
            f"simulation of {self.robot.name!r} became unstable at t = {t:.3f} s (MuJoCo reset the diverged "
            f"state; nothing of it was recorded): the stiffest servo, joint {joint.name!r}, has kp {self.kp[j]:.4g} "
            f"{'N m/rad' if joint.revolute else 'N/m'} at a {self.timestep * 1e3:g} ms step; lower kp= or bandwidth="
        )

    def run(self, trajectory: SineTrajectory, duration: float = 10.0, sample_dt: float = 0.1) -> Measurements:
        """Drive every joint along ``trajectory`` from rest and record the state.

        Parameters
        ----------
        trajectory : SineTrajectory
            Joint commands; the arm starts at rest at the command for t = 0.
        duration : float
            Simulated time, s; positive, at most :data:`MAX_SIMULATION_STEPS` physics steps.
        sample_dt : float
            Sampling period, s; a multiple of the physics step, at most ``duration``.

        Returns
        -------
        Measurements
            ``round(duration / sample_dt) + 1`` samples with ``q`` from ``qpos``, ``position`` and
            ``orientation`` of the tool site, ``time`` and the ``command`` at each sample.

        Raises
        ------
        DataError
            For a duration or sampling period that is not a positive finite time, a period that
            is longer than the duration or not a multiple of the step, or too many steps.
        """
        sample_dt, every, n_samples, n_steps = self._schedule(trajectory, duration, sample_dt)
        dt, d = self.timestep, self.mj_data
        times: NDArray[Any] = np.arange(n_samples) * every * dt
        stepper = Stepper(self.mj_model, d)
        per = max(1, RUN_CHUNK_STEPS // every)  # samples per chunk: the commands of a chunk are known before it
        out = (np.empty((n_samples, len(self._ind))), np.empty((n_samples, 3)), np.empty((n_samples, 3, 3)))
        for first in range(0, n_samples - 1, per):
            commands = trajectory(np.arange(first * every, min(first + per, n_samples - 1) * every) * dt)
            if first == 0:
                self._reset(commands[0])
            t0 = d.time
            states, sensors, start = stepper.roll(np.ascontiguousarray(self._target(commands)), sensors=not self._mimic)
            bad = stepper.unstable(states, t0)
            if bad is not None:
                raise self._unstable(t0 + (bad + 1) * dt)
            self._record(stepper, (start, states, sensors), every, first, out)
        for o, v in zip(out, self._sample()):  # the last state, which no step follows
            o[-1] = v
        qs, ps, Rs = out
        meta = self._meta(sample_dt_s=sample_dt, trajectory={"type": "sine", **trajectory.to_dict()})
        return Measurements(qs, ps, time=times, command=trajectory(times), meta=meta, orientation=Rs)

    def _record(
        self,
        stepper: Stepper,
        chunk: tuple[NDArray, NDArray, NDArray],
        every: int,
        first: int,
        out: tuple[NDArray, ...],
    ) -> None:
        """Samples ``first`` onwards, one every ``every`` steps, from a chunk's ``(start, states, sensors)`` into ``out``.

        The sensors are the tool site read from each step's state (bit for bit ``_sample``'s); an arm with
        mimic joints is read state by state instead, its followers put exactly on their mimic law.
        """
        q, p, R = out
        start, states, sensors = chunk
        k = len(states) // every
        if not self._mimic:
            n, a = len(self._ind), self._sensors
            s = sensors[::every, a : a + n + 12]  # the state before each sampled step: the chunk's start first
            q[first : first + k] = self._reading(s[:, :n])
            p[first : first + k] = s[:, n : n + 3]
            R[first : first + k] = s[:, n + 3 :].reshape(k, 3, 3).transpose(0, 2, 1)  # the axes are R's columns
            return
        for j in range(k):
            stepper.set(start[: stepper.size] if j == 0 else states[j * every - 1])
            q[first + j], p[first + j], R[first + j] = self._sample()
        stepper.set(states[-1])

    def _schedule(self, trajectory: SineTrajectory, duration: float, sample_dt: float) -> tuple[float, int, int, int]:
        """The checked sampling of :meth:`run`: ``(sample_dt, steps per sample, samples, steps)``."""
        n = self.robot.n_joints
        if trajectory.n_joints != n:
            raise DataError(f"trajectory has {trajectory.n_joints} joints, robot {self.robot.name!r} has {n}")
        duration = _positive(duration, "duration", "seconds")
        sample_dt = _positive(sample_dt, "sample_dt", "seconds")
        if sample_dt > duration:
            raise DataError(f"sample_dt= {sample_dt:g} s is longer than duration= {duration:g} s")
        dt = self.timestep
        every = int(round(sample_dt / dt))
        if every < 1 or abs(every * dt - sample_dt) > 1e-9 * max(sample_dt, 1.0):
            raise DataError(f"sample period {sample_dt} s is not a multiple of the physics step {dt} s")
        n_samples = int(round(duration / sample_dt)) + 1
        n_steps = (n_samples - 1) * every
        if n_steps > MAX_SIMULATION_STEPS:
            raise DataError(
                f"duration= {duration:g} s needs {n_steps:.3g} physics steps of {dt:g} s; "
                f"the limit is {MAX_SIMULATION_STEPS:.0e} (MAX_SIMULATION_STEPS)"
            )
        return sample_dt, every, n_samples, n_steps

    def _meta(self, **what: Any) -> dict[str, Any]:
        """The metadata of a recording: the robot, MuJoCo and its step, ``what`` was recorded, the servos."""
        head = {"robot": self.robot.name, "source": "mujoco", "mujoco_version": mujoco.__version__}
        return {**head, "timestep_s": self.timestep, **what, "servo": self._servo_meta()}

    def settle(
        self, poses: ArrayLike, *, max_time: float | None = None, velocity_tol: float = 1e-6, min_time: float = 0.2
    ) -> Measurements:
        """Drive the arm to each pose in turn, wait until it is still, and record it.

        Parameters
        ----------
        poses : array_like, shape (K, n)
            Commanded joint values, rad or m; K >= 1.
        max_time : float, optional
            Longest wait per pose, s; a pose not settled by then raises. Default: the
            simulator's ``settle_time``.
        velocity_tol : float
            Settled when every joint speed is below this, rad/s (or m/s).
        min_time : float
            Shortest wait per pose, s.

        Returns
        -------
        Measurements
            K samples; ``q`` is the settled ``qpos`` (it differs from the command by the
            servo's deflection under gravity, unless the servos compensate gravity),
            ``command`` the targets.

        Raises
        ------
        SettleError
            If a pose does not settle within ``max_time``: it names the pose and the joint
            still moving, and what to change.
        """
        poses = self._poses(poses)
        max_time = self.settle_time if max_time is None else _positive(max_time, "max_time", "s")
        velocity_tol = _positive(velocity_tol, "velocity_tol", "rad/s")
        min_time = _positive(min_time, "min_time", "s", zero=True)
        self._reset(poses[0])
        stepper = Stepper(self.mj_model, self.mj_data)
        samples = []
        for k, target in enumerate(poses):
            self._wait(stepper, k, poses, self._target(target), (min_time, max_time), velocity_tol)
            samples.append(self._sample())
        qs, ps, Rs = (np.array(v) for v in zip(*samples))
        meta = self._meta(settle_velocity_tol=velocity_tol, settle_time_s=max_time)
        return Measurements(qs, ps, time=None, command=poses.copy(), meta=meta, orientation=Rs)

    def _wait(
        self, stepper: Stepper, k: int, poses: NDArray[np.float64], ctrl: NDArray[np.float64],
        wait: tuple[float, float], velocity_tol: float,
    ) -> None:  # fmt: skip
        """Step towards servo target ``ctrl`` (n,) until the arm is still (see :meth:`settle`), in chunks.

        The first chunk is the shortest wait, ``wait = (min_time, max_time)``; the stopping test runs on
        every step's state, and the data is left at the first still one, as a test after every step leaves it.
        """
        d, dt = self.mj_data, self.timestep
        d.ctrl[:] = ctrl
        t_start, size = d.time, max(1, int(round(wait[0] / dt)))
        block = np.tile(ctrl, (max(size, SETTLE_CHUNK_STEPS), 1))  # the constant target, a row per step
        while True:
            t0 = d.time
            states, _, start = stepper.roll(block[:size])
            waited = states[:, 0] - t_start
            still = (waited >= wait[0]) & (stepper.speed(states) < velocity_tol)
            ends = still | (waited > wait[1])
            i = int(np.argmax(ends)) if ends.any() else None
            bad = stepper.unstable(states, t0)
            if bad is not None and (i is None or bad < i):
                raise self._unstable(t0 + (bad + 1) * dt)
            if i is None:
                size = SETTLE_CHUNK_STEPS
            elif still[i]:
                if i < size - 1:  # the arm was still before the chunk's end: go back to that step
                    stepper.rewind(start, states, i, ctrl)
                return
            else:
                stepper.set(states[i])
                raise self._not_settled(k, len(poses), poses[k], wait[1], velocity_tol)

    def _poses(self, poses: ArrayLike) -> NDArray[np.float64]:
        q = np.atleast_2d(np.asarray(poses, dtype=float))
        n = self.robot.n_joints
        if q.ndim != 2 or q.shape[1] != n or q.shape[0] < 1 or not np.all(np.isfinite(q)):
            raise DataError(f"poses must be finite with shape (K, {n}), K >= 1, got {q.shape}")
        return q

    def _not_settled(
        self, k: int, count: int, target: NDArray[np.float64], max_time: float, velocity_tol: float
    ) -> SettleError:
        d = self.mj_data
        speed = np.abs(self._reading(d.qvel[self._ind]))  # the independent joints, in reading units
        j = int(np.argmax(speed))
        joint = self.robot.independent_joints[j]
        unit = joint_unit(joint.revolute)
        offset = float(self._reading(d.qpos[self._ind])[j] - target[j])
        detail = (
            f"did not settle within {max_time:g} s: joint {joint.name!r} still moves at {speed[j]:.3g} {unit}/s "
            f"(settled means below {velocity_tol:g} {unit}/s), {offset:+.3g} {unit} from its command "
            f"(servo kp {self.kp[j]:.4g}, bandwidth {self.servo.bandwidth:g} Hz, gravity compensation "
            f"{'on' if self.gravity_compensation else 'off'})"
        )
        hint = "raise settle_time= (or max_time=), or stiffen the servos with ServoSettings(bandwidth=..., kp=...)"
        if not self.gravity_compensation:
            hint += " or ServoSettings(gravity_compensation=True)"
        q = ", ".join(f"{v:.4g}" for v in target)
        return SettleError(
            f"poses[{k}] of {count} (q = [{q}]) {detail}; {hint}",
            pose=k,
            joint=joint.name,
            speed=float(speed[j]),
            offset=offset,
            settle_time=max_time,
            detail=detail,
            gravity_compensation=self.gravity_compensation,
            count=count,
            command=tuple(float(v) for v in target),
        )

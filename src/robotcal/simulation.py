"""Measurement by multibody simulation (the paper's Step 2), with MuJoCo.

The simulated robot is built from a :class:`~robotcal.robot.RobotModel` through
:class:`mujoco.MjSpec`, so the simulated arm and the model share one description: one body per
link whose frame *is* the link's DH frame, a hinge (or slide) per joint, the link's mass and
inertia, gravity on and contacts off, and a site at the tool point. Each joint is driven by a
position servo (stiffness ``kp``, critically damped about the zero pose), so it lags its command
under gravity and inertia as a real servo does.

Recorded joint values are the simulator's ``qpos`` and recorded positions are the tool site's
world position computed from that same state (``mj_step`` leaves positions one step behind, so
the kinematics are recomputed before each sample); the commands are kept only to report the
tracking error.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from robotcal.errors import DataError, SimulationError
from robotcal.measurements import Measurements
from robotcal.robot import Inertial, RobotModel
from robotcal.kinematics import row_at_zero

_DEFAULT_INERTIAL = Inertial(0.1, (0.0, 0.0, 0.0), (1e-4, 1e-4, 1e-4, 0.0, 0.0, 0.0))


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
        arrs = [np.atleast_1d(np.asarray(getattr(self, f), dtype=float)) for f in ("amplitude", "frequency", "phase", "offset")]
        n = max(a.size for a in arrs)
        for name, a in zip(("amplitude", "frequency", "phase", "offset"), arrs):
            if a.size not in (1, n) or not np.all(np.isfinite(a)):
                raise DataError(f"sine trajectory: {name} must be finite with 1 or {n} entries")
            object.__setattr__(self, name, np.broadcast_to(a, (n,)).copy())

    @classmethod
    def paper(cls, n: int) -> "SineTrajectory":
        """The paper's trajectory: every joint follows sin(t)."""
        return cls(np.ones(n), np.ones(n), np.zeros(n), np.zeros(n))

    @property
    def n_joints(self) -> int:
        return int(self.amplitude.size)

    def __call__(self, t: ArrayLike) -> NDArray[np.float64]:
        """Joint commands, shape (len(t), n), at times ``t`` (s)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))[:, None]
        return self.offset + self.amplitude * np.sin(self.frequency * t + self.phase)

    def to_dict(self) -> dict[str, list[float]]:
        return {k: getattr(self, k).tolist() for k in ("amplitude", "frequency", "phase", "offset")}


@dataclass(frozen=True)
class ServoSettings:
    """Position servos of the simulated arm.

    Attributes
    ----------
    kp : float
        Stiffness, N m/rad (revolute) or N/m (prismatic).
    dampratio : float
        Damping ratio of each servo about the zero pose (MuJoCo computes kv from it).
    armature : float
        Reflected rotor inertia per joint, kg m^2 (or kg); geared actuators have one.
    """

    kp: float = 2000.0
    dampratio: float = 1.0
    armature: float = 0.05


def _quat(R: NDArray[np.float64]) -> NDArray[np.float64]:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R).ravel())
    return q


def _num(v: Any) -> str:
    return " ".join(repr(float(x)) for x in np.atleast_1d(v))


def mjcf_xml(model: RobotModel, *, timestep: float = 1e-3, servo: ServoSettings = ServoSettings(), gravity: bool = True) -> str:
    """MJCF document of ``model``: bodies in the link frames, joints, servos and a tool site.

    Numbers are written in full precision, so the document's kinematics are the model's to
    machine precision. The document is built with :mod:`xml.etree.ElementTree`, which escapes
    every name. :func:`build_spec` parses exactly this text, so the simulator and an
    exported file cannot differ.

    Parameters
    ----------
    model : RobotModel
        The robot to simulate (for a calibration study, the *as-built* robot).
    timestep : float
        Physics step, s.
    servo : ServoSettings
        Position-servo gains.
    gravity : bool
        Gravity -9.81 m/s^2 along the world z axis when True.
    """
    root = ET.Element("mujoco", model=model.name)  # ElementTree escapes every name
    ET.SubElement(root, "compiler", angle="radian", autolimits="false")
    opt = ET.SubElement(root, "option", timestep=_num(timestep), integrator="implicitfast",
                        gravity=f"0 0 {-9.81 if gravity else 0.0!r}")
    ET.SubElement(opt, "flag", contact="disable")
    body = ET.SubElement(ET.SubElement(root, "worldbody"), "body", name="base", pos=_num(model.base[:3, 3]),
                         quat=_num(_quat(model.base[:3, :3])))
    for i, j in enumerate(model.joints, start=1):
        A0 = row_at_zero(j)
        R0, p0 = A0[:3, :3], A0[:3, 3]
        inertial = j.inertial or _DEFAULT_INERTIAL
        if j.convention == "urdf":
            axis, jpos = np.array(j.axis), np.array(j.axis_point)
        elif j.convention == "mdh":
            axis, jpos = np.array([0.0, 0.0, 1.0]), np.zeros(3)
        else:  # the joint moves about/along z of the previous frame, seen from this body
            axis, jpos = R0.T @ np.array([0.0, 0.0, 1.0]), -R0.T @ p0
        body = ET.SubElement(body, "body", name=f"link{i}", pos=_num(p0), quat=_num(_quat(R0)))
        ET.SubElement(body, "inertial", pos=_num(inertial.com), mass=_num(inertial.mass), fullinertia=_num(inertial.inertia))
        limited = j.limited and j.mimic is None  # a mimic follower's range is its leader's business
        rng = {"range": _num(j.limits), "limited": "true"} if limited else {"limited": "false"}
        ET.SubElement(body, "joint", name=j.name, type="hinge" if j.revolute else "slide", axis=_num(axis), pos=_num(jpos),
                      **rng, armature=_num(servo.armature))
        start = -R0.T @ p0  # a thin visual capsule from the parent's origin (no mass, no contact)
        if np.linalg.norm(start) > 1e-6:
            ET.SubElement(body, "geom", type="capsule", fromto=f"{_num(start)} 0 0 0", size="0.02", contype="0",
                          conaffinity="0", mass="0", rgba="0.6 0.6 0.7 1")
    ET.SubElement(body, "site", name="tool", pos=_num(model.tool[:3, 3]), quat=_num(_quat(model.tool[:3, :3])), size="0.01")
    for k, m in enumerate(model.markers, start=2):  # further markers, in the tool frame
        ET.SubElement(body, "site", name=f"marker{k}", pos=_num(model.tool[:3, 3] + model.tool[:3, :3] @ np.array(m)),
                      size="0.008")
    act = ET.SubElement(root, "actuator")
    for j in model.independent_joints:
        ET.SubElement(act, "position", name="servo_" + j.name, joint=j.name, kp=_num(servo.kp), dampratio=_num(servo.dampratio))
    mimics = [j for j in model.joints if j.mimic is not None]  # follower = multiplier * leader (offset in the body)
    if mimics:
        eq = ET.SubElement(root, "equality")
        for j in mimics:
            ET.SubElement(eq, "joint", joint1=j.name, joint2=j.mimic.joint, polycoef=f"0 {_num(j.mimic.multiplier)} 0 0 0",
                          solref="0.002 1", solimp="0.99 0.999 0.001")
    ET.indent(root)
    return ET.tostring(root, encoding="unicode") + "\n"


def build_spec(model: RobotModel, *, timestep: float = 1e-3, servo: ServoSettings = ServoSettings(), gravity: bool = True) -> mujoco.MjSpec:
    """MuJoCo specification of ``model``, parsed from :func:`mjcf_xml`.

    Body ``link{i}`` carries joint ``model.joints[i-1].name`` and servo ``servo_{name}``; the
    site ``tool`` sits at the tool frame.
    """
    return mujoco.MjSpec.from_string(mjcf_xml(model, timestep=timestep, servo=servo, gravity=gravity))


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


class Simulator:
    """A simulated robot: the compiled MuJoCo model of a description, and its state.

    Parameters
    ----------
    model : RobotModel
        The robot to simulate (the truth of a simulation study).
    timestep : float
        Physics step, s (1 ms or finer).
    servo : ServoSettings
        Servo gains.
    """

    def __init__(self, model: RobotModel, *, timestep: float = 1e-3, servo: ServoSettings = ServoSettings()):
        if not (0 < timestep <= 1e-3):
            raise SimulationError(f"physics step must be in (0, 1 ms], got {timestep} s")
        self.robot = model
        self.servo = servo
        try:
            self.mj_model = build_spec(model, timestep=timestep, servo=servo).compile()
        except ValueError as e:  # MuJoCo reports compile problems as ValueError
            raise SimulationError(f"cannot build MuJoCo model of {model.name!r}: {_our_names(model, str(e))}") from None
        self.mj_data = mujoco.MjData(self.mj_model)
        self._ind = np.array([i for i, j in enumerate(model.joints) if j.mimic is None])  # qpos of q's columns
        self._mimic = len(self._ind) < len(model.joints)
        self._site = mujoco.mj_name2id(self.mj_model, mujoco.mjtObj.mjOBJ_SITE, "tool")
        self._bodies = [mujoco.mj_name2id(self.mj_model, mujoco.mjtObj.mjOBJ_BODY, f"link{i}") for i in range(1, len(model.joints) + 1)]

    def _qpos(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """Every joint's qpos (mimic followers included) from independent values ``q`` (n,)."""
        from robotcal.kinematics import joint_values

        return joint_values(self.robot, q) if self._mimic else q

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
        for k in range(N):  # MuJoCo evaluates one state at a time
            d.qpos[:] = self._qpos(q[k])
            mujoco.mj_kinematics(m, d)
            tool[k, :3, :3] = d.site_xmat[self._site].reshape(3, 3)
            tool[k, :3, 3] = d.site_xpos[self._site]
            links[k, :, :3, :3] = d.xmat[self._bodies].reshape(n, 3, 3)
            links[k, :, :3, 3] = d.xpos[self._bodies]
        return tool, links

    def _reset(self, q0: NDArray[np.float64]) -> None:
        m, d = self.mj_model, self.mj_data
        mujoco.mj_resetData(m, d)
        d.qpos[:] = self._qpos(q0)
        d.qvel[:] = 0.0
        d.ctrl[:] = q0
        mujoco.mj_forward(m, d)

    def _sample(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        m, d = self.mj_model, self.mj_data
        if self._mimic:  # record the state with the followers exactly on their mimic law (the equality is soft)
            qpos = d.qpos.copy()
            d.qpos[:] = self._qpos(qpos[self._ind])
            mujoco.mj_kinematics(m, d)
            out = d.qpos[self._ind].copy(), d.site_xpos[self._site].copy(), d.site_xmat[self._site].reshape(3, 3).copy()
            d.qpos[:] = qpos
            return out
        mujoco.mj_kinematics(m, d)  # positions of the current qpos, not of the previous step
        return d.qpos.copy(), d.site_xpos[self._site].copy(), d.site_xmat[self._site].reshape(3, 3).copy()

    def _check_state(self, t: float) -> None:
        d = self.mj_data
        if not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))):
            raise SimulationError(f"simulation of {self.robot.name!r} became unstable at t = {t:.3f} s")

    def run(self, trajectory: SineTrajectory, duration: float = 10.0, sample_dt: float = 0.1) -> Measurements:
        """Drive every joint along ``trajectory`` from rest and record the state.

        Parameters
        ----------
        trajectory : SineTrajectory
            Joint commands; the arm starts at rest at the command for t = 0.
        duration : float
            Simulated time, s.
        sample_dt : float
            Sampling period, s; a multiple of the physics step.

        Returns
        -------
        Measurements
            ``round(duration / sample_dt) + 1`` samples with ``q`` from ``qpos``, ``position`` and
            ``orientation`` of the tool site, ``time`` and the ``command`` at each sample.
        """
        n = self.robot.n_joints
        if trajectory.n_joints != n:
            raise DataError(f"trajectory has {trajectory.n_joints} joints, robot {self.robot.name!r} has {n}")
        dt = self.timestep
        every = int(round(sample_dt / dt))
        if every < 1 or abs(every * dt - sample_dt) > 1e-9 * max(sample_dt, 1.0):
            raise DataError(f"sample period {sample_dt} s is not a multiple of the physics step {dt} s")
        n_samples = int(round(duration / sample_dt)) + 1
        n_steps = (n_samples - 1) * every
        t_steps = np.arange(n_steps + 1) * dt
        commands = trajectory(t_steps)
        m, d = self.mj_model, self.mj_data
        self._reset(commands[0])
        qs, ps, Rs = [], [], []
        for step in range(n_steps + 1):
            if step % every == 0:
                qk, pk, Rk = self._sample()
                qs.append(qk)
                ps.append(pk)
                Rs.append(Rk)
            if step == n_steps:
                break
            d.ctrl[:] = commands[step]
            mujoco.mj_step(m, d)
            if step % every == 0:
                self._check_state(d.time)
        sample_idx = np.arange(n_samples) * every
        meta = {
            "robot": self.robot.name,
            "source": "mujoco",
            "mujoco_version": mujoco.__version__,
            "timestep_s": dt,
            "sample_dt_s": sample_dt,
            "trajectory": {"type": "sine", **trajectory.to_dict()},
            "servo": {"kp": self.servo.kp, "dampratio": self.servo.dampratio, "armature": self.servo.armature},
        }
        return Measurements(np.array(qs), np.array(ps), t_steps[sample_idx], commands[sample_idx], meta, np.array(Rs))

    def settle(self, poses: ArrayLike, *, max_time: float = 5.0, velocity_tol: float = 1e-6, min_time: float = 0.2) -> Measurements:
        """Drive the arm to each pose in turn, wait until it is still, and record it.

        Parameters
        ----------
        poses : array_like, shape (K, n)
            Commanded joint values, rad or m.
        max_time : float
            Longest wait per pose, s; a pose not settled by then raises.
        velocity_tol : float
            Settled when every joint speed is below this, rad/s (or m/s).
        min_time : float
            Shortest wait per pose, s.

        Returns
        -------
        Measurements
            K samples; ``q`` is the settled ``qpos`` (it differs from the command by the
            servo's deflection under gravity), ``command`` the targets.

        Raises
        ------
        SimulationError
            If a pose does not settle within ``max_time``.
        """
        poses = np.atleast_2d(np.asarray(poses, dtype=float))
        n = self.robot.n_joints
        if poses.shape[1] != n or not np.all(np.isfinite(poses)):
            raise DataError(f"poses must be finite with shape (K, {n}), got {poses.shape}")
        m, d = self.mj_model, self.mj_data
        self._reset(poses[0])
        qs, ps, Rs = [], [], []
        dt = self.timestep
        for k, target in enumerate(poses):
            d.ctrl[:] = target
            t0 = d.time
            while True:
                mujoco.mj_step(m, d)
                waited = d.time - t0
                if waited >= min_time and np.max(np.abs(d.qvel)) < velocity_tol:
                    break
                if waited > max_time:
                    raise SimulationError(
                        f"pose {k} did not settle within {max_time} s (max joint speed {np.max(np.abs(d.qvel)):.3g})"
                    )
                if int(round(waited / dt)) % 100 == 0:
                    self._check_state(d.time)
            qk, pk, Rk = self._sample()
            qs.append(qk)
            ps.append(pk)
            Rs.append(Rk)
        meta = {"robot": self.robot.name, "source": "mujoco", "mujoco_version": mujoco.__version__,
                "timestep_s": dt, "settle_velocity_tol": velocity_tol}
        return Measurements(np.array(qs), np.array(ps), None, poses.copy(), meta, np.array(Rs))

"""The MJCF the simulator is built from: bodies in the link frames, joints, servos and sites."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from robotcal.core._errors import DataError, SimulationError
from robotcal.kinematics._chain import row_at_zero
from robotcal.model._robot import Inertial, RobotModel

_DEFAULT_INERTIAL = Inertial(0.1, (0.0, 0.0, 0.0), (1e-4, 1e-4, 1e-4, 0.0, 0.0, 0.0))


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


@dataclass(frozen=True)
class ServoSettings:
    r"""Position servos of the simulated arm.

    Each joint i gets the stiffness :math:`k_{p,i} = \max(k_p, (2 \pi f)^2 M_{ii}^{max})`,
    where f is ``bandwidth`` and :math:`M_{ii}^{max}` the largest diagonal entry of the
    joint-space inertia matrix (armature included) over the zero pose and 256 seeded
    configurations within the joint limits: the joint's own load, the other joints held. A
    light arm keeps the fixed gain ``kp``; a heavy one gets gains that hold it at the
    bandwidth everywhere. A joint whose gain was raised is damped at ``dampratio`` for its
    largest inertia (so over-damped elsewhere); one that kept ``kp`` is damped as MuJoCo's
    ``dampratio`` does it, at the zero pose, but at least so much that its motion decays at
    ``dampratio * 2 pi f / 4`` (1/s) at its largest inertia and settles within seconds. The
    built-in arms keep ``kp`` and MuJoCo's damping on every joint.

    Attributes
    ----------
    kp : float
        Smallest stiffness, N m/rad (revolute) or N/m (prismatic); 0 for bandwidth-only gains.
    dampratio : float
        Damping ratio of each servo (MuJoCo computes kv from it at the zero pose).
    armature : float
        Reflected rotor inertia per joint, kg m^2 (or kg); geared actuators have one.
    bandwidth : float
        Natural frequency each joint's servo reaches at least, Hz, whatever its load; 0 keeps
        the fixed gain ``kp`` on every joint.
    gravity_compensation : bool or None
        Add each link's gravity torque to its joints (MuJoCo ``gravcomp``), as an industrial
        controller does: the arm then settles at its commands instead of sagging by
        (gravity torque) / kp. None (the default) turns it on exactly when the bandwidth raised
        some joint's stiffness above ``kp`` (a heavy arm); the built-in arms keep the plain
        servo and sag. The recorded joint values are the simulator's state either way.
    """

    kp: float = 2000.0
    dampratio: float = 1.0
    armature: float = 0.05
    bandwidth: float = 2.0
    gravity_compensation: bool | None = None

    def __post_init__(self) -> None:
        if self.gravity_compensation not in (None, True, False):
            raise SimulationError(
                f"servo gravity_compensation= must be True, False or None, got {self.gravity_compensation!r}"
            )
        for name in ("kp", "dampratio", "armature", "bandwidth"):
            v = getattr(self, name)
            if (
                isinstance(v, bool)
                or not isinstance(v, (int, float, np.floating, np.integer))
                or not np.isfinite(v)
                or v < 0
            ):
                raise SimulationError(f"servo {name}= must be a finite non-negative number, got {v!r}")
        if self.dampratio <= 0:
            raise SimulationError(f"servo dampratio= must be positive, got {self.dampratio!r}")
        if self.kp == 0 and self.bandwidth == 0:
            raise SimulationError("servo kp= and bandwidth= are both 0: the joints would have no stiffness")

    def to_dict(self) -> dict[str, Any]:
        return {
            "kp_min": float(self.kp),
            "bandwidth_hz": float(self.bandwidth),
            "dampratio": float(self.dampratio),
            "armature": float(self.armature),
            "gravity_compensation": self.gravity_compensation,
        }


def _quat(R: NDArray[np.float64]) -> NDArray[np.float64]:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R).ravel())
    return q


def _num(v: Any) -> str:
    return " ".join(repr(float(x)) for x in np.atleast_1d(v))


def mjcf_xml(
    model: RobotModel, *, timestep: float = 1e-3, servo: ServoSettings = ServoSettings(), gravity: bool = True
) -> str:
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
    opt = ET.SubElement(
        root, "option", timestep=_num(timestep), integrator="implicitfast", gravity=f"0 0 {-9.81 if gravity else 0.0!r}"
    )
    ET.SubElement(opt, "flag", contact="disable")
    body = ET.SubElement(
        ET.SubElement(root, "worldbody"),
        "body",
        name="base",
        pos=_num(model.base[:3, 3]),
        quat=_num(_quat(model.base[:3, :3])),
    )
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
        ET.SubElement(
            body, "inertial", pos=_num(inertial.com), mass=_num(inertial.mass), fullinertia=_num(inertial.inertia)
        )
        lo, hi = j.limits
        limited = (math.isfinite(lo) or math.isfinite(hi)) and j.mimic is None  # a follower's range is its leader's
        big = 1e10  # MuJoCo has no half-open range: an open end far away
        rng: dict[str, Any] = (
            {"range": _num([lo if math.isfinite(lo) else -big, hi if math.isfinite(hi) else big]), "limited": "true"}
            if limited
            else {"limited": "false"}
        )
        ET.SubElement(
            body,
            "joint",
            name=j.name,
            type="hinge" if j.revolute else "slide",
            axis=_num(axis),
            pos=_num(jpos),
            **rng,
            armature=_num(servo.armature),
        )
        start = -R0.T @ p0  # a thin visual capsule from the parent's origin (no mass, no contact)
        if np.linalg.norm(start) > 1e-6:
            ET.SubElement(
                body,
                "geom",
                type="capsule",
                fromto=f"{_num(start)} 0 0 0",
                size="0.02",
                contype="0",
                conaffinity="0",
                mass="0",
                rgba="0.6 0.6 0.7 1",
            )
    ET.SubElement(
        body, "site", name="tool", pos=_num(model.tool[:3, 3]), quat=_num(_quat(model.tool[:3, :3])), size="0.01"
    )
    for k, m in enumerate(model.markers, start=2):  # further markers, in the tool frame
        ET.SubElement(
            body,
            "site",
            name=f"marker{k}",
            pos=_num(model.tool[:3, 3] + model.tool[:3, :3] @ np.array(m)),
            size="0.008",
        )
    act = ET.SubElement(root, "actuator")
    for j in model.independent_joints:
        ET.SubElement(
            act, "position", name="servo_" + j.name, joint=j.name, kp=_num(servo.kp), dampratio=_num(servo.dampratio)
        )
    mimics = [j for j in model.joints if j.mimic is not None]  # follower = multiplier * leader (offset in the body)
    if mimics:
        eq = ET.SubElement(root, "equality")
        for j in mimics:
            assert j.mimic is not None
            ET.SubElement(
                eq,
                "joint",
                joint1=j.name,
                joint2=j.mimic.joint,
                polycoef=f"0 {_num(j.mimic.multiplier)} 0 0 0",
                solref="0.002 1",
                solimp="0.99 0.999 0.001",
            )
    ET.indent(root)
    return ET.tostring(root, encoding="unicode") + "\n"


def build_spec(
    model: RobotModel, *, timestep: float = 1e-3, servo: ServoSettings = ServoSettings(), gravity: bool = True
) -> mujoco.MjSpec:
    """MuJoCo specification of ``model``, parsed from :func:`mjcf_xml`.

    Body ``link{i}`` carries joint ``model.joints[i-1].name`` and servo ``servo_{name}``; the
    site ``tool`` sits at the tool frame.
    """
    return mujoco.MjSpec.from_string(mjcf_xml(model, timestep=timestep, servo=servo, gravity=gravity))

"""The MuJoCo model of a robot: an :class:`mujoco.MjSpec` built by calls, and its MJCF export.

:func:`build_spec` adds the bodies (one per link, in the link frame), joints, inertials, visual
capsules, sites, position servos and mimic equalities to an empty :class:`mujoco.MjSpec` by
calls; the simulator compiles that spec. :func:`mjcf_xml` writes the same spec as MJCF text.

It does not use ``MjSpec.to_xml``: in MuJoCo 4.0.1 that prints 6 significant digits (and the
compiled, not the specified, values: inertias diagonalised, quaternions and axes normalised),
so a file written by it moves a body by up to ~5e-7 m and changes a mass by up to ~5e-6 kg. :func:`spec_xml`
writes the elements and attributes that :func:`build_spec` sets, every number as Python's
shortest round-tripping ``repr``, so the exported file compiles to the simulator's model bit
for bit (``tests/test_mjspec.py`` checks both facts).
"""

from __future__ import annotations

import math
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robotcal.core import MissingExtraError, RobotcalWarning, SimulationError
from robotcal.io._drive_terms import motor_tendons
from robotcal.kinematics import Compliance, row_at_zero
from robotcal.model import Inertial, Joint, RobotModel, joint_friction

try:
    import mujoco
except ImportError as _e:  # the [sim] extra
    raise MissingExtraError("mujoco", str(_e)) from None

_DEFAULT_INERTIAL = Inertial(0.1, (0.0, 0.0, 0.0), (1e-4, 1e-4, 1e-4, 0.0, 0.0, 0.0))


@dataclass(frozen=True, kw_only=True)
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


def _joint_range(j: Joint) -> tuple[bool, list[float]]:
    """(limited, range) of joint ``j``: MuJoCo has no half-open range, so an open end is far away."""
    lo, hi = j.limits
    limited = (math.isfinite(lo) or math.isfinite(hi)) and j.mimic is None  # a follower's range is its leader's
    big = 1e10
    return limited, ([lo if math.isfinite(lo) else -big, hi if math.isfinite(hi) else big] if limited else [0.0, 0.0])


SPRING_DAMPING = 0.01
"""Damping of an elastic joint's link-side spring per unit stiffness, s (its deflection settles in ~10 ms)."""


def _add_spring(body: Any, j: Joint, stiffness: float, axis: Any, jpos: Any, servo: ServoSettings) -> None:
    """The link-side joint ``{name}_link`` of an elastic joint: a spring (springref 0) after the motor side."""
    body.add_joint(
        name=j.name + "_link",
        type=mujoco.mjtJoint.mjJNT_HINGE if j.revolute else mujoco.mjtJoint.mjJNT_SLIDE,
        axis=axis,
        pos=jpos,
        limited=mujoco.mjtLimited.mjLIMITED_FALSE,
        stiffness=[float(stiffness), 0.0, 0.0],
        springref=0.0,
        damping=[SPRING_DAMPING * float(stiffness), 0.0, 0.0],
        armature=float(servo.armature),
    )


def _add_link(
    parent: Any,
    i: int,
    j: Joint,
    servo: ServoSettings,
    stiffness: float = 0.0,
    drive: NDArray[np.float64] | None = None,
) -> Any:
    """Body ``link{i}`` under ``parent`` in the frame of row ``j``, with its inertial, joint(s) and capsule
    (a ``stiffness`` > 0 adds the link-side spring joint); ``drive`` (fv, fc, fo, Ia) of the model's friction
    family gives the motor-side joint's damping, frictionloss and armature."""
    A0 = row_at_zero(j)
    R0, p0 = A0[:3, :3], A0[:3, 3]
    inertial = j.inertial or _DEFAULT_INERTIAL
    body = parent.add_body(name=f"link{i}", pos=p0, quat=_quat(R0))
    body.explicitinertial = True
    body.ipos, body.mass, body.fullinertia = list(inertial.com), float(inertial.mass), list(inertial.inertia)
    axis, jpos = j.row.joint_axis()  # the joint's line in this body's frame
    limited, rng = _joint_range(j)
    body.add_joint(
        name=j.name,
        type=mujoco.mjtJoint.mjJNT_HINGE if j.revolute else mujoco.mjtJoint.mjJNT_SLIDE,
        axis=axis,
        pos=jpos,
        limited=mujoco.mjtLimited.mjLIMITED_TRUE if limited else mujoco.mjtLimited.mjLIMITED_FALSE,
        range=rng,
        armature=float(servo.armature if drive is None else drive[3]),
    )
    if drive is not None:  # the offset fo has no MuJoCo joint attribute
        jt = body.joints[-1]
        jt.damping, jt.frictionloss = [float(drive[0]), 0.0, 0.0], float(drive[1])
    if stiffness > 0:
        _add_spring(body, j, stiffness, axis, jpos, servo)
    start = -R0.T @ p0  # a thin visual capsule from the parent's origin (no mass, no contact)
    if np.linalg.norm(start) > 1e-6:
        body.add_geom(
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            fromto=[*start, 0.0, 0.0, 0.0],
            size=[0.02, 0.0, 0.0],
            contype=0,
            conaffinity=0,
            mass=0.0,
            rgba=[0.6, 0.6, 0.7, 1.0],
        )
    return body


def _add_sites(body: Any, model: RobotModel) -> None:
    """Site ``tool`` at the tool frame and ``marker{k}`` (k = 2, 3, ...) at the further markers."""
    tool = np.asarray(model.tool, dtype=float)
    body.add_site(name="tool", pos=tool[:3, 3], quat=_quat(tool[:3, :3]), size=[0.01, 0.005, 0.005])
    for k, m in enumerate(model.markers, start=2):  # in the tool frame
        body.add_site(name=f"marker{k}", pos=tool[:3, 3] + tool[:3, :3] @ np.array(m), size=[0.008, 0.005, 0.005])
    load = _elastic(model)[1]
    if load is not None and load.mass > 0:  # the compliance family's payload: a point mass fixed in the tool frame
        b = body.add_body(name="payload", pos=tool[:3, 3] + tool[:3, :3] @ np.array(load.com))
        b.explicitinertial, b.mass = True, float(load.mass)
        b.ipos, b.fullinertia = [0.0, 0.0, 0.0], [1e-6 * load.mass] * 3 + [0.0] * 3


def rigid_where_negative(model: RobotModel) -> RobotModel:
    """``model`` with every negative compliance set to 0 (rigid), with a :class:`RobotcalWarning` naming them."""
    fam = next((f for f in model.families if isinstance(f, Compliance)), None)
    bad = [k for k, v in (fam.values if fam is not None else ()) if v < 0]
    if not bad:
        return model
    warnings.warn(
        f"model {model.name!r}: compliance {', '.join(bad)} < 0 has no spring: written as rigid joint(s)",
        RobotcalWarning,
        stacklevel=3,
    )
    return model.with_parameters({k: 0.0 for k in bad})


def _elastic(model: RobotModel) -> tuple[list[float], Any]:
    """Per row, the stiffness of an elastic joint (1 / c of the compliance family; 0: rigid), and its payload."""
    fam = next((f for f in model.families if isinstance(f, Compliance)), None)
    if fam is None:
        return [0.0] * len(model.joints), None
    c = dict(zip((p.name for p in fam.params(model)), (p.nominal for p in fam.params(model))))
    out = []
    for i, j in enumerate(model.joints):
        ci = c.get(f"c{i + 1}", 0.0)
        if ci < 0:
            raise SimulationError(f"joint {j.name!r}: compliance c{i + 1} = {ci:.3g} is negative: no spring has it")
        out.append(1.0 / ci if ci > 0 else 0.0)
    return out, fam.payload


def _add_servos(spec: mujoco.MjSpec, model: RobotModel, servo: ServoSettings) -> None:
    """A position servo ``servo_{name}`` per independent joint, and the mimic laws as joint equalities."""
    for j in model.independent_joints:
        act = spec.add_actuator(name="servo_" + j.name, target=j.name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=float(servo.kp), dampratio=float(servo.dampratio))
    for j in model.joints:  # follower = multiplier * leader (the offset is in the body)
        if j.mimic is not None:
            eq = spec.add_equality(
                type=mujoco.mjtEq.mjEQ_JOINT,
                name1=j.name,
                name2=j.mimic.joint,
                solref=[0.002, 1.0],
            )
            data, imp = np.array(eq.data), np.array(eq.solimp)  # MuJoCo's defaults beyond what is set
            data[:5] = [0.0, float(j.mimic.multiplier), 0.0, 0.0, 0.0]  # polycoef
            imp[:3] = [0.99, 0.999, 0.001]
            eq.data, eq.solimp = data, imp


def _add_motor_tendons(spec: mujoco.MjSpec, model: RobotModel) -> None:
    """A fixed tendon ``motor{m}`` per coupled motor of the motor family: its length ``sum_j C[m, j] q_j`` is the
    motor's angle (joint-side), and its ``armature``, ``damping`` and ``frictionloss`` are ``Iam``, ``fvm``, ``fcm``
    (:func:`robotcal.io._drive_terms.motor_tendons`), which MuJoCo applies through C^T as the motor family does."""
    for t in motor_tendons(model):
        if t["armature"] < 0:
            raise SimulationError(
                f"model {model.name!r}: tendon {t['name']!r}: rotor inertia {t['armature']:.4g} < 0 (MuJoCo refuses a "
                "negative tendon armature; mjcf_string writes it as 0)"
            )
        tendon = spec.add_tendon(name=t["name"], armature=t["armature"], frictionloss=t["frictionloss"])
        tendon.damping = [t["damping"], 0.0, 0.0]
        for name, coef in t["joints"]:
            tendon.wrap_joint(name, coef)


def _kept(model: RobotModel) -> dict[str, float]:
    """The inertia family's values kept for links whose parameters are no rigid body's (empty without)."""
    return next((dict(f.values) for f in model.families if f.kind == "inertia"), {})


def build_spec(
    model: RobotModel, *, timestep: float = 1e-3, servo: ServoSettings = ServoSettings(), gravity: bool = True
) -> mujoco.MjSpec:
    """MuJoCo specification of ``model``, built by :class:`mujoco.MjSpec` calls.

    Body ``link{i}`` (in the frame of row i) carries joint ``model.joints[i-1].name`` and servo
    ``servo_{name}``; the site ``tool`` sits at the tool frame and ``marker{k}`` at the further
    markers; a mimic joint follows its leader through a joint equality. Angles are radians,
    contacts are off and the integrator is ``implicitfast``. A model with the compliance family
    (:class:`~robotcal.kinematics.Compliance`) is an elastic arm: a joint with ``c_i > 0`` gets a
    second, link-side joint ``{name}_link`` on the same axis after the motor side (which the servo
    drives and the encoder reads), a spring of stiffness ``1 / c_i`` (``springref`` 0, damped by
    :data:`SPRING_DAMPING`), the family's payload is a body ``payload`` on the last link, and gravity
    is the family's (given in the robot's base frame). The friction family gives each joint's ``damping``,
    ``frictionloss`` and ``armature`` (``fv``, ``fc``, ``Ia``; without it every joint has ``servo.armature``),
    and each coupled motor of the motor family is a fixed tendon ``motor{m}`` (:func:`_add_motor_tendons`).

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
    spec = mujoco.MjSpec()
    spec.modelname = model.name
    spec.compiler.degree, spec.compiler.autolimits = False, False
    spec.option.timestep = float(timestep)
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.gravity = [0.0, 0.0, -9.81 if gravity else 0.0]
    fam = next((f for f in model.families if isinstance(f, Compliance)), None)
    if fam is not None and gravity:  # the compliance family's gravity is in the robot's base frame
        spec.option.gravity = (np.asarray(model.base, dtype=float)[:3, :3] @ np.array(fam.gravity)).tolist()
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    base = np.asarray(model.base, dtype=float)
    body = spec.worldbody.add_body(name="base", pos=base[:3, 3], quat=_quat(base[:3, :3]))
    kept = [
        f"{j.name!r}" for j in model.joints if j.inertial is None and f"m{model.joints.index(j) + 1}" in _kept(model)
    ]
    if kept:
        raise SimulationError(
            f"model {model.name!r}: joint(s) {', '.join(kept)} have dynamic parameters that are no rigid body's "
            "(kept in the inertia family, without an inertial): identify them with physical consistency"
        )
    drive = joint_friction(model)
    for i, (j, k) in enumerate(zip(model.joints, _elastic(model)[0]), start=1):
        body = _add_link(body, i, j, servo, k, None if drive is None else drive[i - 1])
    _add_sites(body, model)
    _add_servos(spec, model, servo)
    _add_motor_tendons(spec, model)
    return spec


# ----------------------------------------------------------------------------- export


def _num(v: Any) -> str:
    return " ".join(repr(float(x)) for x in np.atleast_1d(v))


def _body_xml(parent: ET.Element, b: Any) -> None:
    """``b`` and its subtree as MJCF under ``parent``: inertial, joints, geoms, sites, then the child bodies."""
    el = ET.SubElement(parent, "body", name=b.name, pos=_num(b.pos), quat=_num(b.quat))
    if b.gravcomp:  # not set by build_spec; the simulator may add it
        el.set("gravcomp", _num(b.gravcomp))
    if b.explicitinertial:
        ET.SubElement(el, "inertial", pos=_num(b.ipos), mass=_num(b.mass), fullinertia=_num(b.fullinertia))
    for jt in b.joints:
        slide = jt.type == mujoco.mjtJoint.mjJNT_SLIDE
        limited = jt.limited == mujoco.mjtLimited.mjLIMITED_TRUE
        attrs = {"name": jt.name, "type": "slide" if slide else "hinge", "axis": _num(jt.axis), "pos": _num(jt.pos)}
        attrs |= {"range": _num(jt.range), "limited": "true"} if limited else {"limited": "false"}
        if jt.stiffness[0] > 0:  # an elastic joint's link-side spring
            attrs |= {"stiffness": _num(jt.stiffness[0]), "springref": _num(jt.springref)}
        attrs |= {"damping": _num(jt.damping[0])} if jt.damping[0] else {}
        attrs |= {"frictionloss": _num(jt.frictionloss)} if jt.frictionloss else {}
        ET.SubElement(el, "joint", attrs, armature=_num(jt.armature))
    for g in b.geoms:  # the visual capsules
        ET.SubElement(
            el,
            "geom",
            type="capsule",
            fromto=_num(g.fromto),
            size=_num(g.size[0]),
            contype=str(g.contype),
            conaffinity=str(g.conaffinity),
            mass=_num(g.mass),
            rgba=" ".join(str(x) for x in np.asarray(g.rgba, dtype=np.float32)),  # float32: its shortest text
        )
    for s in b.sites:
        ET.SubElement(el, "site", name=s.name, pos=_num(s.pos), quat=_num(s.quat), size=_num(s.size))
    for child in b.bodies:
        _body_xml(el, child)


def _tendons_xml(root: ET.Element, spec: mujoco.MjSpec) -> None:
    """The coupled motors' fixed tendons: their joints' coefficients, armature, damping and frictionloss."""
    if spec.tendons:
        el = ET.SubElement(root, "tendon")
        for t in spec.tendons:
            attrs = {"name": t.name, "armature": _num(t.armature), "damping": _num(t.damping[0])}
            fixed = ET.SubElement(el, "fixed", attrs, frictionloss=_num(t.frictionloss))
            for w in t.path:
                ET.SubElement(fixed, "joint", joint=w.target.name, coef=_num(w.coef))


def _actuators_xml(root: ET.Element, spec: mujoco.MjSpec) -> None:
    """The position servos (``biasprm[2]`` > 0 is a damping ratio) and the joint equalities."""
    if spec.actuators:
        act = ET.SubElement(root, "actuator")
        for a in spec.actuators:
            ET.SubElement(
                act, "position", name=a.name, joint=a.target, kp=_num(a.gainprm[0]), dampratio=_num(a.biasprm[2])
            )
    if spec.equalities:
        eq = ET.SubElement(root, "equality")
        for e in spec.equalities:
            ET.SubElement(
                eq,
                "joint",
                joint1=e.name1,
                joint2=e.name2,
                polycoef=_num(e.data[:5]),
                solref=_num(e.solref),
                solimp=_num(e.solimp),
            )


def spec_xml(spec: mujoco.MjSpec) -> str:
    """MJCF text of a spec made by :func:`build_spec`, every number in full precision.

    Writes the elements and attributes :func:`build_spec` sets (not a general MJCF writer);
    the text compiles to the same :class:`mujoco.MjModel` as ``spec`` itself, bit for bit.
    Built with :mod:`xml.etree.ElementTree`, which escapes every name.
    """
    root = ET.Element("mujoco", model=spec.modelname)
    ET.SubElement(root, "compiler", angle="degree" if spec.compiler.degree else "radian", autolimits="false")
    opt = ET.SubElement(
        root,
        "option",
        timestep=_num(spec.option.timestep),
        integrator=mujoco.mjtIntegrator(spec.option.integrator).name.removeprefix("mjINT_").lower(),
        gravity=_num(spec.option.gravity),
    )
    if spec.option.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT:
        ET.SubElement(opt, "flag", contact="disable")
    world = ET.SubElement(root, "worldbody")
    for b in spec.worldbody.bodies:
        _body_xml(world, b)
    _tendons_xml(root, spec)
    _actuators_xml(root, spec)
    ET.indent(root)
    return ET.tostring(root, encoding="unicode") + "\n"


def mjcf_xml(
    model: RobotModel, *, timestep: float = 1e-3, servo: ServoSettings = ServoSettings(), gravity: bool = True
) -> str:
    """MJCF document of ``model``: the text of :func:`build_spec`'s spec (see :func:`spec_xml`).

    Numbers are written in full precision, so the document compiles to the simulator's model
    exactly and its kinematics are the model's to machine precision.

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
    return spec_xml(build_spec(model, timestep=timestep, servo=servo, gravity=gravity))

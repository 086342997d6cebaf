"""MJCF in and out: a MuJoCo body tree as a robot description, and a robot as MJCF.

Reading first checks the XML with :mod:`defusedxml` (no entity expansion, no external
references), then lets MuJoCo parse it (defaults, ``<include>``, angle units and orientation
forms are MuJoCo's own), removes mesh geoms and mesh assets so that no mesh file is needed,
and compiles. The chain from the world to the tip body becomes ``urdf`` rows: each body's
pose in its parent is the row's origin, its hinge or slide joint (axis and position in the
body frame) the joint motion, and ``-ref`` the joint offset. Bodies without joints are folded
into the next row's origin or, after the last joint, into the tool transform (with the tip
site's pose when one is named).

Writing is :func:`robotcal.io._mjcf_writer.mjcf_xml`, the text the simulator itself is built
from: bodies in the link frames, joints, position servos and the ``tool`` site, in full
precision.
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import mujoco
import numpy as np

from robotcal.core._errors import ModelError, RobotcalWarning
from robotcal.io._urdf import GRIPPER_WORDS, MAX_LENGTH, UNLIMITED
from robotcal.io._xml import merge_inertials, move_inertial, parse_xml
from robotcal.io._yaml import warn_repair
from robotcal.model._robot import Joint, Mimic, RobotModel, repair_inertia


def _pose(pos: np.ndarray, quat: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, np.asarray(quat, dtype=float))
    T[:3, :3], T[:3, 3] = R.reshape(3, 3), pos
    return T


def _compile(spec: mujoco.MjSpec, p: Path, repair: bool) -> mujoco.MjModel:
    """Compile, naming the body of an invalid inertial; ``repair`` makes such inertials consistent."""
    for _ in range(len(spec.bodies) + 1):
        try:
            return spec.compile()
        except ValueError as e:
            msg = " ".join(str(e).split())
            found = re.search(r"Element name '([^']*)'", msg)
            body = spec.body(found.group(1)) if found and found.group(1) else None
            if body is None or "inertia" not in msg and "mass" not in msg:
                raise ModelError(f"{p}: MuJoCo cannot read it ({msg})") from None
            what = msg.split("Element name")[0].replace("Error:", "").strip().rstrip(";, ")
            if not repair:
                raise ModelError(
                    f"{p}: body {body.name!r}: physically invalid inertial ({what}); pass "
                    "repair_inertia=True to make it consistent"
                ) from None
            full = np.array(body.fullinertia, dtype=float)
            six = full if np.all(np.isfinite(full)) else np.r_[np.array(body.inertia, dtype=float), 0.0, 0.0, 0.0]
            fixed = repair_inertia(float(body.mass), six.tolist())
            warn_repair(f"{p}: body {body.name!r}: {what}; " + ("made consistent" if fixed else "taken as massless"))
            six = fixed[1] if fixed else (1e-9, 1e-9, 1e-9, 0.0, 0.0, 0.0)
            body.mass = fixed[0] if fixed else 0.0
            if np.all(np.isfinite(full)):
                body.fullinertia = list(six)
            else:  # a diagonal inertia stays diagonal: raising two moments keeps the principal axes
                body.inertia = list(six[:3])
    raise ModelError(f"{p}: MuJoCo cannot compile it after repairing the inertials")


def _ancestors(m: mujoco.MjModel, b: int) -> list[int]:
    """Body ``b`` and its ancestors up to the world (0)."""
    out = [b]
    while b != 0:
        b = int(m.body_parentid[b])
        out.append(b)
    return out


def _mimics(m: mujoco.MjModel, p: Path) -> dict[int, tuple[int, float, float, bool]]:
    """Active joint equalities ``q1 - ref1 = c0 + c1 (q2 - ref2)``: follower -> (leader or -1, c1, c0, non-linear)."""
    out = {}
    for e in range(m.neq):
        if m.eq_type[e] != mujoco.mjtEq.mjEQ_JOINT or not m.eq_active0[e]:
            continue
        c = m.eq_data[e][:5]
        out[int(m.eq_obj1id[e])] = (int(m.eq_obj2id[e]), float(c[1]), float(c[0]), bool(np.any(c[2:] != 0)))
    return out


def read_mjcf(
    path: str | Path, tip_body: str | None = None, tip_site: str | None = None, *, repair_inertia: bool = False
) -> RobotModel:
    """Load the chain from the world to ``tip_body`` of an MJCF file.

    Parameters
    ----------
    path : str or Path
    tip_body : str, optional
        Default: the site's body when ``tip_site`` is given, else the only leaf body, unless the
        chain to it ends in coupled or gripper joints (see :data:`robotcal.io._urdf.GRIPPER_WORDS`).
    tip_site : str, optional
        Site whose frame becomes the tool frame. Default: the tip body's site named ``tool``
        (as robotcal's own export writes it), else the tip body's frame, with a warning when
        the body has other sites.
    repair_inertia : bool
        Make physically invalid inertials consistent (with a warning naming the body) instead
        of raising.

    Returns
    -------
    RobotModel
        Joints without a range are unlimited. A joint of the chain coupled to another by an
        active linear ``<equality><joint>`` is a mimic joint (multiplier ``polycoef[1]``);
        couplings outside the chain are ignored.

    Raises
    ------
    ModelError
        Unsafe or invalid XML, unknown names, several leaves, a body with several joints or a
        ball or free joint, an invalid inertial, a coupling to a joint outside the chain or a
        non-linear one, coordinates beyond :data:`MAX_LENGTH`.
    """
    p = Path(path)
    parse_xml(p, "MJCF")  # refuse unsafe XML before MuJoCo reads it
    try:
        spec = mujoco.MjSpec.from_file(str(p))
        for g in list(spec.geoms):
            if g.type == mujoco.mjtGeom.mjGEOM_MESH:
                spec.delete(g)
        for m in list(spec.meshes):
            spec.delete(m)
        spec.compiler.boundmass, spec.compiler.boundinertia = 1e-6, 1e-9  # bodies that lost their mesh
    except ValueError as e:
        raise ModelError(f"{p}: MuJoCo cannot read it ({' '.join(str(e).split())})") from None
    m = _compile(spec, p, repair_inertia)
    name_of = lambda obj, i: mujoco.mj_id2name(m, obj, i)  # noqa: E731
    site = -1
    if tip_site is not None:
        site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, tip_site)
        if site < 0:
            raise ModelError(f"{p}: no site {tip_site!r}; pass tip_site= with one of the file's sites")
        if tip_body is None:
            tip_body = name_of(mujoco.mjtObj.mjOBJ_BODY, int(m.site_bodyid[site]))
    automatic = tip_body is None
    if automatic:
        parents = set(m.body_parentid[1:].tolist())
        leaves = [b for b in range(1, m.nbody) if b not in parents]
        if len(leaves) != 1:
            names = ", ".join(name_of(mujoco.mjtObj.mjOBJ_BODY, b) or f"#{b}" for b in leaves[:20])
            paths = [set(_ancestors(m, b)) for b in leaves]
            common = set.intersection(*paths) - {0} if paths else set()
            branch = max(common, key=lambda b: len(_ancestors(m, b)), default=0)
            at = f", branching at {name_of(mujoco.mjtObj.mjOBJ_BODY, branch) or 'the world'!r}" if leaves else ""
            raise ModelError(
                f"{p}: the body tree ends in {len(leaves)} leaves ({names}){at}; pass tip_link= (the tip "
                "body) or tip_site="
            )
        tip = leaves[0]
    else:
        tip = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, tip_body)
        if tip < 0:
            raise ModelError(f"{p}: no body {tip_body!r}; pass tip_link= with a body of the file")
    if site >= 0 and int(m.site_bodyid[site]) != tip:
        raise ModelError(f"{p}: site {tip_site!r} is not on body {tip_body!r}")
    if site < 0:  # no site asked for: robotcal's own export names its tool frame "tool"
        on_tip = [i for i in range(m.nsite) if int(m.site_bodyid[i]) == tip]
        named = [i for i in on_tip if name_of(mujoco.mjtObj.mjOBJ_SITE, i) == "tool"]
        if named:
            site = named[0]
        elif on_tip:
            sites = ", ".join(name_of(mujoco.mjtObj.mjOBJ_SITE, i) or f"#{i}" for i in on_tip[:10])
            warnings.warn(
                RobotcalWarning(
                    f"{p}: the tool frame is the frame of body {name_of(mujoco.mjtObj.mjOBJ_BODY, tip)!r}; the body has "
                    f"site(s) {sites}: pass tip_site= to measure at one"
                ),
                stacklevel=2,
            )
    path_bodies = []
    b = tip
    while b != 0:
        path_bodies.append(b)
        b = int(m.body_parentid[b])
    path_bodies.reverse()

    couplings = _mimics(m, p)
    loop_types = {int(mujoco.mjtEq.mjEQ_CONNECT), int(mujoco.mjtEq.mjEQ_WELD)}
    closures = [
        e
        for e in range(m.neq)
        if int(m.eq_type[e]) in loop_types
        and m.eq_active0[e]
        and {int(m.eq_obj1id[e]), int(m.eq_obj2id[e])} & set(path_bodies)
    ]
    if closures:
        warnings.warn(
            RobotcalWarning(
                f"{p}: {len(closures)} connect/weld equality constraint(s) close a loop through the chain; the chain is "
                "read as an open one and the loop is ignored"
            ),
            stacklevel=2,
        )
    if automatic:  # an automatic chain never ends in gripper joints
        moving = [b for b in path_bodies if m.body_jntnum[b] > 0]
        trailing: list[int] = []
        for b in reversed(moving):
            jid = int(m.body_jntadr[b])
            words = (
                f"{name_of(mujoco.mjtObj.mjOBJ_JOINT, jid) or ''} {name_of(mujoco.mjtObj.mjOBJ_BODY, b) or ''}".lower()
            )
            if jid not in couplings and not any(w in words for w in GRIPPER_WORDS):
                break
            trailing.insert(0, b)
        if trailing and len(trailing) < len(moving):
            arm_end = name_of(mujoco.mjtObj.mjOBJ_BODY, int(m.body_parentid[trailing[0]]))
            names = ", ".join(name_of(mujoco.mjtObj.mjOBJ_JOINT, int(m.body_jntadr[b])) or "?" for b in trailing)
            raise ModelError(
                f"{p}: the only chain ends in gripper or coupled joint(s) {names}; pass tip_link= to "
                f"choose where the arm ends (tip_link={arm_end!r} for the arm alone)"
            )
    rows: list[Joint] = []
    parts: list = []
    pending = np.eye(4)
    in_chain: dict[int, str] = {}
    for b in path_bodies:
        bname = name_of(mujoco.mjtObj.mjOBJ_BODY, b) or f"body{b}"
        if np.abs(m.body_pos[b]).max() > MAX_LENGTH:
            raise ModelError(f"{p}: body {bname!r}: position {m.body_pos[b].tolist()} is beyond {MAX_LENGTH:g} m")
        if m.body_jntnum[b] and np.abs(m.jnt_pos[m.body_jntadr[b]]).max() > MAX_LENGTH:
            raise ModelError(f"{p}: body {bname!r}: joint position is beyond {MAX_LENGTH:g} m")
        T = _pose(m.body_pos[b], m.body_quat[b])
        R: np.ndarray = np.zeros(9)
        mujoco.mju_quat2Mat(R, m.body_iquat[b])
        R = R.reshape(3, 3)
        part = (float(m.body_mass[b]), m.body_ipos[b].copy(), R @ np.diag(m.body_inertia[b]) @ R.T)
        nj = int(m.body_jntnum[b])
        if nj == 0:
            pending = pending @ T
            if rows:
                parts.append(move_inertial(part, pending))
            continue
        if nj > 1:
            raise ModelError(f"{p}: body {bname!r} has {nj} joints; one hinge or slide per body is supported")
        jid = int(m.body_jntadr[b])
        jtype = int(m.jnt_type[jid])
        if jtype not in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE):
            raise ModelError(f"{p}: body {bname!r}: only hinge and slide joints are supported")
        if rows:
            rows[-1] = _with(rows[-1], parts)
        revolute = jtype == mujoco.mjtJoint.mjJNT_HINGE
        ref = float(m.qpos0[m.jnt_qposadr[jid]])
        offset = -ref
        jname = name_of(mujoco.mjtObj.mjOBJ_JOINT, jid) or f"joint{len(rows) + 1}"
        mimic = None
        if jid in couplings:
            leader, c1, c0, nonlinear = couplings[jid]
            lname = name_of(mujoco.mjtObj.mjOBJ_JOINT, leader) if leader >= 0 else None
            if leader < 0 or nonlinear:
                raise ModelError(
                    f"{p}: joint {jname!r} is held by a {'constant' if leader < 0 else 'non-linear'} "
                    "joint equality; only linear couplings to another joint (mimic) are supported"
                )
            lref = float(m.qpos0[m.jnt_qposadr[leader]])
            mimic = Mimic(lname or f"#{leader}", c1)
            offset = c0 - c1 * lref  # row angle q1 - ref1 = c0 + c1 (q2 - ref2), with q2 the leader's value
        in_chain[jid] = jname
        lo, hi = m.jnt_range[jid] if m.jnt_limited[jid] else (-np.inf, np.inf)
        limits = (-np.inf if lo < -UNLIMITED else float(lo), np.inf if hi > UNLIMITED else float(hi))  # as for URDF
        try:
            rows.append(
                Joint(
                    name=jname,
                    theta=offset if revolute else 0.0,
                    d=0.0 if revolute else offset,
                    a=0.0,
                    alpha=0.0,
                    type="revolute" if revolute else "prismatic",
                    convention="urdf",
                    limits=limits,
                    origin=tuple((pending @ T).ravel()),
                    axis=tuple(m.jnt_axis[jid]),
                    axis_point=tuple(m.jnt_pos[jid]),
                    mimic=mimic,
                    link=bname if name_of(mujoco.mjtObj.mjOBJ_BODY, b) else "",
                )
            )
        except ModelError as e:
            raise ModelError(f"{p}: body {bname!r}: {e}") from None
        pending = np.eye(4)
        parts = [part]
    if not rows:
        raise ModelError(f"{p}: no hinge or slide joint between the world and the tip body")
    for j in rows:
        if j.mimic is not None and j.mimic.joint not in in_chain.values():
            raise ModelError(
                f"{p}: joint {j.name!r} mimics joint {j.mimic.joint!r}, which is not in the chain to "
                f"{name_of(mujoco.mjtObj.mjOBJ_BODY, tip) or 'the tip'}; choose tip_link= so that both are in it"
            )
    rows[-1] = _with(rows[-1], parts)
    tool = pending @ (_pose(m.site_pos[site], m.site_quat[site]) if site >= 0 else np.eye(4))
    if np.abs(tool[:3, 3]).max() > MAX_LENGTH:
        raise ModelError(f"{p}: the tool frame is beyond {MAX_LENGTH:g} m")
    try:
        return RobotModel(name=spec.modelname or p.stem, joints=tuple(rows), tool=tool, description=f"MJCF {p.name}")
    except ModelError as e:
        raise ModelError(f"{p}: {e}") from None


def _with(j: Joint, parts: list) -> Joint:
    from dataclasses import replace

    inertial = merge_inertials([q for q in parts if q[0] > 1e-5])
    return replace(j, inertial=inertial) if inertial is not None else j

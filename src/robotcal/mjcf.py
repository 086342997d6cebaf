"""MJCF in and out: a MuJoCo body tree as a robot description, and a robot as MJCF.

Reading first checks the XML with :mod:`defusedxml` (no entity expansion, no external
references), then lets MuJoCo parse it (defaults, ``<include>``, angle units and orientation
forms are MuJoCo's own), removes mesh geoms and mesh assets so that no mesh file is needed,
and compiles. The chain from the world to the tip body becomes ``urdf`` rows: each body's
pose in its parent is the row's origin, its hinge or slide joint (axis and position in the
body frame) the joint motion, and ``-ref`` the joint offset. Bodies without joints are folded
into the next row's origin or, after the last joint, into the tool transform (with the tip
site's pose when one is named).

Writing is :func:`robotcal.simulation.mjcf_xml`, the text the simulator itself is built
from: bodies in the link frames, joints, position servos and the ``tool`` site, in full
precision.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from robotcal._formats import merge_inertials, move_inertial, parse_xml
from robotcal.errors import ModelError
from robotcal.robot import Joint, RobotModel
from robotcal.simulation import mjcf_xml


def mjcf_string(model: RobotModel) -> str:
    """The MJCF document of ``model``, exactly what the simulator builds it from."""
    return mjcf_xml(model)


def _pose(pos: np.ndarray, quat: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, np.asarray(quat, dtype=float))
    T[:3, :3], T[:3, 3] = R.reshape(3, 3), pos
    return T


def read_mjcf(path: str | Path, tip_body: str | None = None, tip_site: str | None = None) -> RobotModel:
    """Load the chain from the world to ``tip_body`` of an MJCF file.

    Parameters
    ----------
    path : str or Path
    tip_body : str, optional
        Default: the site's body when ``tip_site`` is given, else the only leaf body.
    tip_site : str, optional
        Site whose frame becomes the tool frame.

    Raises
    ------
    ModelError
        Unsafe or invalid XML, unknown names, several leaves, a body with several joints or a
        ball or free joint.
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
        m = spec.compile()
    except ValueError as e:
        raise ModelError(f"{p}: MuJoCo cannot read it ({' '.join(str(e).split())})") from None
    name_of = lambda obj, i: mujoco.mj_id2name(m, obj, i)  # noqa: E731
    site = -1
    if tip_site is not None:
        site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, tip_site)
        if site < 0:
            raise ModelError(f"{p}: no site {tip_site!r}")
        if tip_body is None:
            tip_body = name_of(mujoco.mjtObj.mjOBJ_BODY, int(m.site_bodyid[site]))
    if tip_body is None:
        parents = set(m.body_parentid[1:].tolist())
        leaves = [b for b in range(1, m.nbody) if b not in parents]
        if len(leaves) != 1:
            names = ", ".join(name_of(mujoco.mjtObj.mjOBJ_BODY, b) or f"#{b}" for b in leaves)
            raise ModelError(f"{p}: the body tree ends in {len(leaves)} leaves ({names}); pass the tip body")
        tip = leaves[0]
    else:
        tip = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, tip_body)
        if tip < 0:
            raise ModelError(f"{p}: no body {tip_body!r}")
    if site >= 0 and int(m.site_bodyid[site]) != tip:
        raise ModelError(f"{p}: site {tip_site!r} is not on body {tip_body!r}")
    path_bodies = []
    b = tip
    while b != 0:
        path_bodies.append(b)
        b = int(m.body_parentid[b])
    path_bodies.reverse()

    rows: list[Joint] = []
    parts: list = []
    pending = np.eye(4)
    for b in path_bodies:
        T = _pose(m.body_pos[b], m.body_quat[b])
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, m.body_iquat[b])
        R = R.reshape(3, 3)
        part = (float(m.body_mass[b]), m.body_ipos[b].copy(), R @ np.diag(m.body_inertia[b]) @ R.T)
        bname = name_of(mujoco.mjtObj.mjOBJ_BODY, b) or f"body{b}"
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
        limits = tuple(m.jnt_range[jid]) if m.jnt_limited[jid] else ((-np.pi, np.pi) if revolute else (-1.0, 1.0))
        rows.append(Joint(
            name=name_of(mujoco.mjtObj.mjOBJ_JOINT, jid) or f"joint{len(rows) + 1}",
            theta=-ref if revolute else 0.0, d=0.0 if revolute else -ref, a=0.0, alpha=0.0,
            type="revolute" if revolute else "prismatic", convention="urdf", limits=limits,
            origin=tuple((pending @ T).ravel()), axis=tuple(m.jnt_axis[jid]), axis_point=tuple(m.jnt_pos[jid]),
        ))
        pending = np.eye(4)
        parts = [part]
    if not rows:
        raise ModelError(f"{p}: no hinge or slide joint between the world and the tip body")
    rows[-1] = _with(rows[-1], parts)
    tool = pending @ (_pose(m.site_pos[site], m.site_quat[site]) if site >= 0 else np.eye(4))
    return RobotModel(name=spec.modelname or p.stem, joints=tuple(rows), tool=tool, description=f"MJCF {p.name}")


def _with(j: Joint, parts: list) -> Joint:
    from dataclasses import replace

    inertial = merge_inertials([q for q in parts if q[0] > 1e-5])
    return replace(j, inertial=inertial) if inertial is not None else j

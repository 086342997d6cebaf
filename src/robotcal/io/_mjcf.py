"""MJCF in and out: a MuJoCo body tree as a robot description, and a robot as MJCF.

Reading first checks the XML with :mod:`defusedxml` (no entity expansion, no external
references), then lets MuJoCo parse it (defaults, ``<include>``, angle units and orientation
forms are MuJoCo's own), removes mesh geoms and mesh assets so that no mesh file is needed,
and compiles. The chain from the world to the tip body becomes ``urdf`` rows: each body's
pose in its parent is the row's origin, its hinge or slide joint (axis and position in the
body frame) the joint motion, and ``-ref`` the joint offset. Bodies without joints are folded
into the next row's origin or, after the last joint, into the tool transform (with the tip
site's pose when one is named). The chain's joints' ``damping``, ``frictionloss`` and ``armature``
are the friction family's nominal ``fv``, ``fc``, ``Ia``, and a fixed tendon over several of its joints a
coupled motor of the motor family (:mod:`robotcal.io._drive_terms`); a file without them gets no family.

Writing is :func:`robotcal.io._mjcf_writer.mjcf_xml`: the text of the :class:`mujoco.MjSpec`
the simulator itself is built from (bodies in the link frames, joints, position servos and the
``tool`` site), in full precision.
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np

from robotcal.core import MissingExtraError, ModelError, RobotcalNote, RobotcalWarning
from robotcal.io._drive_terms import nonnegative_drive, warn_losses, with_read_drive, with_read_motors
from robotcal.io._inertia import KEPT, InertiaRule, checked_inertia, inertia_rule
from robotcal.io._mjcf_writer import mjcf_xml, rigid_where_negative
from robotcal.io._urdf import MAX_LENGTH, UNLIMITED
from robotcal.io._xml import default_tip, follower_tail, gripper_named, merge_inertials, move_inertial, parse_xml
from robotcal.io._yaml import warn_gains
from robotcal.model import Joint, Mimic, RobotModel

try:
    import mujoco
except ImportError as _e:  # the [sim] extra
    raise MissingExtraError("mujoco", str(_e)) from None


def mjcf_string(model: RobotModel) -> str:
    """The MJCF document of ``model``, exactly what the simulator builds it from.

    MJCF has no encoder gain: non-zero ones give a :class:`~robotcal.core._errors.RobotcalWarning`
    naming the joints (the simulator applies them to its readings and commands, outside the MJCF).
    An identified compliance below 0 has no spring: that joint is written rigid, with a warning. The joints'
    friction and armature and the coupled motors' tendons are written as :mod:`robotcal.io._drive_terms`
    says; one warning names what is left out (the offsets ``fo``) or written as 0 (a negative drive term).
    """
    warn_gains(model, "MJCF")
    warn_losses(model, "MJCF")
    return mjcf_xml(nonnegative_drive(rigid_where_negative(model)))


def _pose(pos: np.ndarray, quat: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, np.asarray(quat, dtype=float))
    T[:3, :3], T[:3, 3] = R.reshape(3, 3), pos
    return T


def _compile(spec: mujoco.MjSpec, p: Path, repair: InertiaRule) -> mujoco.MjModel:
    """Compile, naming the body of an invalid inertial, refused, left out or made consistent by the rule ``repair``.

    ``"keep"`` (a kinematic reader) compiles the body massless (MuJoCo's bound mass, which the
    rows leave out), with a warning that says the kinematics do not use it.
    """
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
            _repair_body(body, what, p, repair)
    raise ModelError(f"{p}: MuJoCo cannot compile it after repairing the inertials")


def _repair_body(body: mujoco.MjsBody, what: str, p: Path, repair: InertiaRule) -> None:
    """Make the inertial that MuJoCo refused (``what``) consistent, or raise by the rule ``"refuse"``."""
    full = np.array(body.fullinertia, dtype=float)
    six = full if np.all(np.isfinite(full)) else np.r_[np.array(body.inertia, dtype=float), 0.0, 0.0, 0.0]
    fixed = checked_inertia(
        float(body.mass),
        six.tolist(),
        repair=repair,
        problem=what,
        refuse=lambda problem: ModelError(
            f"{p}: body {body.name!r}: physically invalid inertial ({problem}); pass "
            "repair_inertia=True to make it consistent"
        ),
        warning=lambda problem, ok: (
            f"{p}: body {body.name!r}: physically invalid inertial ({problem}); "
            + (KEPT if ok is None else "made consistent" if ok else "taken as massless")
        ),
    )
    six = fixed[1] if fixed else (1e-9, 1e-9, 1e-9, 0.0, 0.0, 0.0)
    body.mass = fixed[0] if fixed else 0.0
    if np.all(np.isfinite(full)):
        body.fullinertia = list(six)
    else:  # a diagonal inertia stays diagonal: raising two moments keeps the principal axes
        body.inertia = list(six[:3])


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
    path: str | Path,
    tip_body: str | None = None,
    tip_site: str | None = None,
    *,
    repair_inertia: bool = False,
    kinematic: bool = False,
) -> RobotModel:
    """Load the chain from the world to ``tip_body`` of an MJCF file.

    Parameters
    ----------
    path : str or Path
    tip_body : str, optional
        Default: the site's body when ``tip_site`` is given, else the chain the body tree implies
        (:func:`_default_tip`: a gripper's fingers and other side branches, and coupled joints at
        the end, are left out; of two arms, the only one that bears a site), with a
        :class:`~robotcal.core._errors.RobotcalNote` saying which and why.
    tip_site : str, optional
        Site whose frame becomes the tool frame. Default: with an automatic chain, the only site
        on the arm's end or the fixed bodies below it; else the tip body's site named ``tool``
        (as robotcal's own export writes it), else the tip body's frame, with a warning when
        the body has other sites.
    repair_inertia : bool
        Make physically invalid inertials consistent (with a warning naming the body) instead
        of raising.
    kinematic : bool
        The caller uses the kinematics only: a physically invalid inertial is left out, with a
        warning naming the body, instead of raising.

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
    spec = _load_spec(p)
    m = _compile(spec, p, inertia_rule(repair_inertia, kinematic))
    couplings = _mimics(m, p)
    tip, site = _tip(m, p, tip_body, tip_site, couplings)
    site = _tool_site(m, p, tip, site, tip_site, tip_body)
    path_bodies = _ancestors(m, tip)[-2::-1]  # world (excluded) to tip
    _warn_loops(m, p, path_bodies)
    rows, parts, pending, in_chain = _rows(m, p, path_bodies, couplings)
    if not rows:
        raise ModelError(f"{p}: no hinge or slide joint between the world and the tip body")
    _check_leaders(m, p, rows, in_chain, tip)
    rows[-1] = _with(rows[-1], parts)
    model = _model(m, p, spec.modelname or p.stem, rows, _tool_frame(m, p, pending, site), (tip, site))
    return with_read_motors(with_read_drive(model, _joint_drive(m, model, in_chain)), _tendons(m, in_chain), str(p))


def _tool_frame(m: mujoco.MjModel, p: Path, pending: np.ndarray, site: int) -> np.ndarray:
    """The tool frame (4, 4) in the last joint's: the fixed bodies after it, then the tool site (-1: none)."""
    tool = pending @ (_pose(m.site_pos[site], m.site_quat[site]) if site >= 0 else np.eye(4))
    if np.abs(tool[:3, 3]).max() > MAX_LENGTH:
        raise ModelError(f"{p}: the tool frame is beyond {MAX_LENGTH:g} m")
    return tool


def _check_leaders(m: mujoco.MjModel, p: Path, rows: list[Joint], in_chain: dict, tip: int) -> None:
    """A mimic joint of the chain follows a joint of the chain (else an error naming both)."""
    for j in rows:
        if j.mimic is not None and j.mimic.joint not in in_chain.values():
            raise ModelError(
                f"{p}: joint {j.name!r} mimics joint {j.mimic.joint!r}, which is not in the chain to "
                f"{_name(m, _BODY, tip) or 'the tip'}; choose tip_link= so that both are in it"
            )


def _model(
    m: mujoco.MjModel, p: Path, name: str, rows: list[Joint], tool: np.ndarray, ends: tuple[int, int]
) -> RobotModel:
    """The robot of an MJCF chain (``ends``: the tip body and the tool site, -1 for none); errors name the file."""
    tip, site = ends
    try:
        tip_name = _name(m, _BODY, tip) or f"body #{tip}"
        site_name = f", site {_name(m, _SITE, site)}" if site >= 0 else ""
        return RobotModel(
            name=name,
            joints=tuple(rows),
            tool=tool,
            description=f"MJCF {p.name}, chain world -> {tip_name}{site_name}",
        )
    except ModelError as e:
        raise ModelError(f"{p}: {e}") from None


_BODY, _JOINT, _SITE = mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_SITE
_TENDON = mujoco.mjtObj.mjOBJ_TENDON


def _joint_drive(m: mujoco.MjModel, model: RobotModel, in_chain: dict[int, str]) -> dict[str, float]:
    """The chain's joints' ``damping``, ``frictionloss`` and ``armature`` (MuJoCo's compiled values, defaults
    applied) as ``fv{i}``, ``fc{i}``, ``Ia{i}`` of row i: what the file says, whatever drives the joint."""
    row = {j.name: i for i, j in enumerate(model.joints, start=1)}
    out: dict[str, float] = {}
    for jid, name in in_chain.items():
        d, i = int(m.jnt_dofadr[jid]), row[name]
        out |= {f"fv{i}": float(m.dof_damping[d]), f"fc{i}": float(m.dof_frictionloss[d])}
        out[f"Ia{i}"] = float(m.dof_armature[d])
    return out


def _tendons(m: mujoco.MjModel, in_chain: dict[int, str]) -> list[dict]:
    """The tendons with an ``armature``, ``damping`` or ``frictionloss``, as
    :func:`robotcal.io._drive_terms.motor_tendons` describes them (a spatial one: ``why`` it is no motor)."""
    out = []
    for t in range(m.ntendon):
        terms = {k: float(getattr(m, f"tendon_{k}")[t]) for k in ("armature", "damping", "frictionloss")}
        if not any(terms.values()):
            continue
        wraps = range(int(m.tendon_adr[t]), int(m.tendon_adr[t]) + int(m.tendon_num[t]))
        joints = [(in_chain.get(int(m.wrap_objid[k])) or _name(m, _JOINT, int(m.wrap_objid[k])) or
                   f"#{int(m.wrap_objid[k])}", float(m.wrap_prm[k])) for k in wraps]  # fmt: skip
        spatial = any(int(m.wrap_type[k]) != int(mujoco.mjtWrap.mjWRAP_JOINT) for k in wraps)
        out.append({"name": _name(m, _TENDON, t) or f"tendon #{t}", "joints": joints, **terms,
                    "why": "a spatial tendon (its length is no sum of joint angles)" if spatial else ""})  # fmt: skip
    return out


def _name(m: mujoco.MjModel, obj: mujoco.mjtObj, i: int) -> str | None:
    return mujoco.mj_id2name(m, obj, i)


def _load_spec(p: Path) -> mujoco.MjSpec:
    """MuJoCo's spec of the file without its mesh geoms and mesh assets (no mesh file is opened)."""
    try:
        spec = mujoco.MjSpec.from_file(str(p))
        for g in list(spec.geoms):
            if g.type == mujoco.mjtGeom.mjGEOM_MESH:
                spec.delete(g)
        for mesh in list(spec.meshes):
            spec.delete(mesh)
        _skip_missing_textures(spec, p)
        spec.compiler.boundmass, spec.compiler.boundinertia = 1e-6, 1e-9  # bodies that lost their mesh
    except ValueError as e:
        raise ModelError(f"{p}: MuJoCo cannot read it ({' '.join(str(e).split())})") from None
    return spec


def _skip_missing_textures(spec: mujoco.MjSpec, p: Path) -> None:
    """Delete the textures whose image files are absent (and the materials' references to them), with a warning.

    Like meshes, textures only draw the robot; unlike meshes, those present are kept.
    """
    folder = Path(spec.modelfiledir or p.parent) / (spec.compiler.texturedir or "")
    missing = []
    for t in list(spec.textures):
        files = [f for f in [t.file, *getattr(t, "cubefiles", [])] if f]
        if files and not all((folder / f).is_file() for f in files):
            missing.append((t.name, next(f for f in files if not (folder / f).is_file())))
            spec.delete(t)
    if not missing:
        return
    gone = {name for name, _ in missing}
    for mat in spec.materials:
        refs = list(mat.textures)
        if any(r in gone for r in refs):
            mat.textures = ["" if r in gone else r for r in refs]
    shown = ", ".join(f"{f!r}" for _, f in missing[:10]) + (
        f", ... ({len(missing) - 10} more)" if len(missing) > 10 else ""
    )
    warnings.warn(
        RobotcalWarning(
            f"{p}: {len(missing)} texture file(s) not found ({shown}); skipped, as meshes are (only drawing uses them)"
        ),
        stacklevel=4,  # read_mjcf's caller
    )


def _tip(m: mujoco.MjModel, p: Path, tip_body: str | None, tip_site: str | None, couplings: dict) -> tuple[int, int]:
    """(tip body, tip site or -1): the ones asked for, else those the body tree implies (:func:`_default_tip`)."""
    site = -1
    if tip_site is not None:
        site = mujoco.mj_name2id(m, _SITE, tip_site)
        if site < 0:
            raise ModelError(f"{p}: no site {tip_site!r}; pass tip_site= with one of the file's sites")
        if tip_body is None:
            tip_body = _name(m, _BODY, int(m.site_bodyid[site]))
    if tip_body is not None:
        tip = mujoco.mj_name2id(m, _BODY, tip_body)
        if tip < 0:
            raise ModelError(f"{p}: no body {tip_body!r}; pass tip_link= with a body of the file")
        return tip, site
    return _default_tip(m, p, couplings)


def _default_tip(m: mujoco.MjModel, p: Path, couplings: dict) -> tuple[int, int]:
    """The tip body and site of the chain the body tree implies, with a note saying which and why.

    The tree's shape decides (:func:`robotcal.io._xml.default_tip`: side branches such as a
    gripper's fingers are left out, and where two arms leave one body the only one that bears a
    site is taken); coupled joints at the end of the chain are left out; the only site on the
    arm's end or the fixed bodies below it is the tool site.
    """
    children: dict[int, list[int]] = {b: [] for b in range(m.nbody)}
    for b in range(1, m.nbody):
        children[int(m.body_parentid[b])].append(b)
    parent = {b: int(m.body_parentid[b]) for b in range(1, m.nbody)}
    moving = {b: bool(m.body_jntnum[b]) for b in range(m.nbody)}
    has_site = set(int(b) for b in m.site_bodyid)

    def label(b: int) -> str:
        return repr(_name(m, _BODY, b) or f"body #{b}") if b else "the world"

    def bearing(b: int) -> bool:
        return any(x in has_site for x in _below(children, b))

    def refuse(what: str) -> ModelError:
        return ModelError(f"{p}: {what}; pass tip_link= (the tip body) or tip_site= to choose the chain")

    follower = {b: bool(m.body_jntnum[b]) and int(m.body_jntadr[b]) in couplings for b in range(m.nbody)}
    choice = default_tip(children, parent, moving, 0, refuse=refuse, follower=follower, bearing=bearing, label=label)
    notes = [choice.note] if choice.note else []
    tip = choice.tip
    moving_path = [b for b in _ancestors(m, tip)[-2::-1] if m.body_jntnum[b] > 0]
    k = follower_tail([int(m.body_jntadr[b]) in couplings for b in moving_path])
    if 0 < k < len(moving_path):  # coupled joints at the end of the only chain: a gripper's
        tip = int(m.body_parentid[moving_path[-k]])
        names = ", ".join(_name(m, _JOINT, int(m.body_jntadr[b])) or "?" for b in moving_path[-k:])
        notes.append(f"coupled joint(s) {names} at its end left out")
        moving_path = moving_path[:-k]
    region = [b for b in _below(children, tip, set(choice.side))] if tip == choice.tip else [tip]
    sites = [i for i in range(m.nsite) if int(m.site_bodyid[i]) in region]
    site = -1
    if len(sites) == 1:
        site, tip = sites[0], int(m.site_bodyid[sites[0]])
        if _name(m, _SITE, site) != "tool":  # robotcal's own export names its tool frame so: nothing to say
            notes.append(f"its only site {_name(m, _SITE, site) or '#' + str(site)!r} is the tool frame")
    last = moving_path[-1] if moving_path else None
    if last is not None and gripper_named(f"{_name(m, _JOINT, int(m.body_jntadr[last]))} {_name(m, _BODY, last)}"):
        notes.append(
            f"its last joint {_name(m, _JOINT, int(m.body_jntadr[last]))!r} is named like a gripper's: pass "
            f"tip_link={_name(m, _BODY, int(m.body_parentid[last]))!r} to end the arm before it"
        )
    if notes:
        warnings.warn(
            RobotcalNote(
                f"{p}: chain the world -> {label(tip)} ({len(moving_path)} moving joints): {'; '.join(notes)}; "
                "tip_link= or tip_site= chooses another"
            ),
            stacklevel=4,  # read_mjcf's caller
        )
    return tip, site


def _below(children: dict[int, list[int]], b: int, skip: set[int] | None = None) -> list[int]:
    """Body ``b`` and every body below it, but the subtrees of ``skip``."""
    out, stack = [], [b]
    while stack:
        n = stack.pop()
        out.append(n)
        stack.extend(c for c in children[n] if not skip or c not in skip)
    return out


def _tool_site(m: mujoco.MjModel, p: Path, tip: int, site: int, tip_site: str | None, tip_body: str | None) -> int:
    """The site of the tool frame: the one asked for (on the tip body), else the tip's ``tool``, else -1."""
    if site >= 0:
        if int(m.site_bodyid[site]) != tip:
            raise ModelError(f"{p}: site {tip_site!r} is not on body {tip_body!r}")
        return site
    on_tip = [i for i in range(m.nsite) if int(m.site_bodyid[i]) == tip]
    named = [i for i in on_tip if _name(m, _SITE, i) == "tool"]  # robotcal's own export names its tool frame so
    if named:
        return named[0]
    if on_tip:
        sites = ", ".join(_name(m, _SITE, i) or f"#{i}" for i in on_tip[:10])
        warnings.warn(
            RobotcalWarning(
                f"{p}: the tool frame is the frame of body {_name(m, _BODY, tip)!r}; the body has "
                f"site(s) {sites}: pass tip_site= to measure at one"
            ),
            stacklevel=3,  # read_mjcf's caller
        )
    return -1


def _warn_loops(m: mujoco.MjModel, p: Path, path_bodies: list[int]) -> None:
    """Warn that active connect or weld equalities through the chain are ignored (it is read as open)."""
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
            stacklevel=3,  # read_mjcf's caller
        )


def _rows(
    m: mujoco.MjModel, p: Path, path_bodies: list[int], couplings: dict
) -> tuple[list[Joint], list, np.ndarray, dict[int, str]]:
    """The rows of the chain's bodies with a joint; the mass parts and the pose since the last joint.

    Returns rows (the last without its inertial yet), the last row's mass parts, the transform
    (4, 4) of the bodies after the last joint and the chain's joint names by id.
    """
    rows: list[Joint] = []
    parts: list = []
    pending = np.eye(4)
    in_chain: dict[int, str] = {}
    for b in path_bodies:
        bname = _name(m, _BODY, b) or f"body{b}"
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
        if rows:
            rows[-1] = _with(rows[-1], parts)
        jid = int(m.body_jntadr[b])
        rows.append(_row(m, p, b, jid, couplings, pending @ T, len(rows)))
        in_chain[jid] = rows[-1].name
        pending = np.eye(4)
        parts = [part]
    return rows, parts, pending, in_chain


def _row(m: mujoco.MjModel, p: Path, b: int, jid: int, couplings: dict, origin: np.ndarray, k: int) -> Joint:
    """The ``urdf`` row of joint ``jid`` of body ``b`` (the ``k``-th row), its body at ``origin`` (4, 4)."""
    bname = _name(m, _BODY, b) or f"body{b}"
    jtype = int(m.jnt_type[jid])
    if jtype not in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE):
        raise ModelError(f"{p}: body {bname!r}: only hinge and slide joints are supported")
    revolute = jtype == mujoco.mjtJoint.mjJNT_HINGE
    offset = -float(m.qpos0[m.jnt_qposadr[jid]])  # -ref
    jname = _name(m, _JOINT, jid) or f"joint{k + 1}"
    mimic = None
    if jid in couplings:
        leader, c1, c0, nonlinear = couplings[jid]
        lname = _name(m, _JOINT, leader) if leader >= 0 else None
        if leader < 0 or nonlinear:
            raise ModelError(
                f"{p}: joint {jname!r} is held by a {'constant' if leader < 0 else 'non-linear'} "
                "joint equality; only linear couplings to another joint (mimic) are supported"
            )
        lref = float(m.qpos0[m.jnt_qposadr[leader]])
        mimic = Mimic(lname or f"#{leader}", c1)
        offset = c0 - c1 * lref  # row angle q1 - ref1 = c0 + c1 (q2 - ref2), with q2 the leader's value
    lo, hi = m.jnt_range[jid] if m.jnt_limited[jid] else (-np.inf, np.inf)
    limits = (-np.inf if lo < -UNLIMITED else float(lo), np.inf if hi > UNLIMITED else float(hi))  # as for URDF
    try:
        return Joint(
            name=jname,
            theta=offset if revolute else 0.0,
            d=0.0 if revolute else offset,
            a=0.0,
            alpha=0.0,
            type="revolute" if revolute else "prismatic",
            convention="urdf",
            limits=limits,
            origin=tuple(origin.ravel()),
            axis=tuple(m.jnt_axis[jid]),
            axis_point=tuple(m.jnt_pos[jid]),
            mimic=mimic,
            link=bname if _name(m, _BODY, b) else "",
        )
    except ModelError as e:
        raise ModelError(f"{p}: body {bname!r}: {e}") from None


def _with(j: Joint, parts: list) -> Joint:
    from dataclasses import replace

    inertial = merge_inertials([q for q in parts if q[0] > 1e-5])
    return replace(j, inertial=inertial) if inertial is not None else j

"""URDF in and out: the kinematic chain of a URDF file, and a calibrated robot as URDF.

Reading takes the chain from a base link to a tip link. Revolute, continuous and prismatic
joints become ``urdf`` rows of a :class:`~robotcal.model._robot.RobotModel` (origin, axis); fixed
joints are folded into the next joint's origin (or, after the last joint, into the tool
transform). Meshes, visuals and collisions are never opened, so a URDF whose ``package://``
meshes are absent still loads. The XML is parsed with :mod:`defusedxml`, which refuses entity
expansion and external references.

The parameters of a URDF model are the joint-origin placement errors (``x{i}``, ``y{i}``,
``z{i}``, ``rx{i}``, ``ry{i}``, ``rz{i}``) and joint offsets (``theta{i}`` or ``d{i}``); the
identification reduces them to their identifiable base set. A moving joint's ``<dynamics damping
friction>`` is the friction family's nominal ``fv``, ``fc`` (:mod:`robotcal.io._drive_terms`; no family
without one), fitted only when asked for.
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path
from typing import Any
from xml.etree.ElementTree import Element, SubElement, indent, tostring

import numpy as np
from numpy.typing import NDArray

from robotcal.core import NUMBER, ModelError, RobotcalNote, RobotcalWarning, matrix_to_rpy, xyz_rpy_to_matrix
from robotcal.io._drive_terms import warn_losses, with_read_drive
from robotcal.io._inertia import KEPT, InertiaRule, checked_inertia, inertia_rule
from robotcal.io._xml import (  # noqa: F401
    GRIPPER_WORDS,
    default_tip,
    follower_tail,
    gripper_named,
    merge_inertials,
    move_inertial,
    parse_xml,
)
from robotcal.io._yaml import warn_gains
from robotcal.model import Joint, Mimic, RobotModel, check_name, joint_friction

_MOVING = {"revolute": "revolute", "continuous": "revolute", "prismatic": "prismatic"}
_KNOWN_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")

MAX_LENGTH = 1e4
"""Largest coordinate accepted in a URDF origin, m (10 km); larger values are refused."""
MAX_ANGLE = 1e4
"""Largest rpy angle accepted in a URDF origin, rad."""
MAX_MASS = 1e6
"""Largest mass (kg) and inertia entry (kg m^2) accepted."""
UNLIMITED = 1e4
"""A joint limit beyond this magnitude (rad or m) is taken as no limit at that end."""


_NUMBER = re.compile(NUMBER)  # the one number grammar (robotcal.core._safe_io)


def _floats(
    text: str | None, n: int, where: str, default: tuple[float, ...], bound: float = MAX_LENGTH
) -> NDArray[np.float64]:
    if text is None:
        return np.array(default, dtype=float)
    parts = text.split()
    if len(parts) != n:
        raise ModelError(f"{where}: expected {n} numbers, got {text[:80]!r}")
    if not all(_NUMBER.fullmatch(v) for v in parts):  # plain ASCII decimals only: no 1_0, no other digits
        if all(_NUMBER.fullmatch(v) or v.lower().lstrip("+-") in ("nan", "inf", "infinity") for v in parts):
            raise ModelError(f"{where}: expected {n} finite numbers, got {text[:80]!r}")
        raise ModelError(f"{where}: expected {n} numbers, got {text[:80]!r}")
    vals = np.array([float(v) for v in parts], dtype=float)
    if not np.all(np.isfinite(vals)):
        raise ModelError(f"{where}: expected {n} finite numbers, got {text[:80]!r}")
    if np.abs(vals).max(initial=0.0) > bound:
        raise ModelError(f"{where}: {text[:80]!r} is beyond the accepted magnitude {bound:g}")
    return vals


def _origin(el: Element | None, where: str) -> NDArray[np.float64]:
    if el is None:
        return np.eye(4)
    xyz = _floats(el.get("xyz"), 3, f"{where} origin xyz", (0.0, 0.0, 0.0), MAX_LENGTH)
    rpy = _floats(el.get("rpy"), 3, f"{where} origin rpy", (0.0, 0.0, 0.0), MAX_ANGLE)
    return xyz_rpy_to_matrix(xyz, rpy)


def _inertial(
    link: Element | None, where: str, repair: InertiaRule
) -> tuple[float, NDArray[np.float64], NDArray[np.float64]] | None:
    """(mass, com (3,), inertia (3, 3) about the com in link axes) of a link, or None.

    Invalid mass properties raise, naming the link, or are kept or made consistent (with a
    :class:`~robotcal.core._errors.RobotcalWarning`), by the rule ``repair``.
    """
    if link is None:
        return None
    el = link.find("inertial")
    if el is None:
        return None
    T = _origin(el.find("origin"), f"{where} inertial")
    m_el, i_el = el.find("mass"), el.find("inertia")
    if m_el is None or i_el is None:
        raise ModelError(f"{where}: inertial needs <mass> and <inertia>")
    mass = float(_floats(m_el.get("value"), 1, f"{where} mass", (0.0,), MAX_MASS)[0])
    names = ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")
    vals = tuple(float(_floats(i_el.get(k), 1, f"{where} inertia {k}", (0.0,), MAX_MASS)[0]) for k in names)
    fixed = checked_inertia(
        mass,
        vals,
        repair=repair,
        refuse=lambda problem: ModelError(
            f"{where}: physically invalid inertial: {problem}; pass repair_inertia=True to make it consistent"
        ),
        warning=lambda problem, ok: (
            f"{where}: physically invalid inertial: {problem}; "
            + (KEPT if ok is None else "made consistent" if ok else "the link is taken as massless")
        ),
    )
    if fixed is None:
        return None
    mass, vals = fixed
    ixx, iyy, izz, ixy, ixz, iyz = vals
    I = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    R = T[:3, :3]
    return mass, T[:3, 3], R @ I @ R.T


class _Tree:
    """The links and joints of a URDF, checked: unique names, one parent per link, no cycle."""

    def __init__(self, root: Element, src: str):
        self.src = src
        self.links: dict[str, Element] = {}
        for el in root.findall("link"):
            name = check_name(el.get("name"), f"{src}: link")
            if name in self.links:
                raise ModelError(f"{src}: link {name!r} is defined twice")
            self.links[name] = el
        self.joints: dict[str, Element] = {}
        self.parent_joint: dict[str, str] = {}  # child link -> joint
        self.children: dict[str, list[str]] = {}
        for el in root.findall("joint"):
            name = check_name(el.get("name"), f"{src}: joint")
            if name in self.joints:
                raise ModelError(f"{src}: joint {name!r} is defined twice")
            jtype = el.get("type")
            if jtype not in _KNOWN_TYPES:
                raise ModelError(f"{src}: joint {name!r}: unknown type {jtype!r} ({', '.join(_KNOWN_TYPES)})")
            ends = []
            for tag in ("parent", "child"):
                e = el.find(tag)
                link = e.get("link") if e is not None else None
                if link is None:
                    raise ModelError(f"{src}: joint {name!r}: needs <{tag} link=...>")
                if link not in self.links:
                    raise ModelError(f"{src}: joint {name!r}: {tag} link {link!r} is not a <link> of the file")
                ends.append(link)
            parent, child = ends
            if parent == child:
                raise ModelError(f"{src}: joint {name!r}: link {child!r} is its own parent (a cycle)")
            if child in self.parent_joint:
                raise ModelError(
                    f"{src}: link {child!r} has two parents: joints {self.parent_joint[child]!r} and {name!r}; "
                    "a URDF is a tree"
                )
            self.joints[name] = el
            self.parent_joint[child] = name
            self.children.setdefault(parent, []).append(child)
        self._check_cycles()

    def parent(self, link: str) -> str:
        el = self.joints[self.parent_joint[link]].find("parent")
        assert el is not None  # checked when the tree was read
        return str(el.get("link"))

    def _check_cycles(self) -> None:
        state: dict[str, int] = {}  # 1: on the current path, 2: leads to a root
        for start in self.links:
            path = []
            n = start
            while state.get(n) is None and n in self.parent_joint:
                state[n] = 1
                path.append(n)
                n = self.parent(n)
            if state.get(n) == 1:  # came back onto the current path
                loop = path[path.index(n) :] + [n]
                raise ModelError(f"{self.src}: links {' -> '.join(reversed(loop))} form a cycle; a URDF is a tree")
            for k in path:
                state[k] = 2
            state.setdefault(n, 2)

    def below(self, base: str) -> list[str]:
        """Every link below ``base`` (depth first), ``base`` included."""
        out, stack = [], [base]
        while stack:
            n = stack.pop()
            out.append(n)
            stack += reversed(self.children.get(n, []))
        return out

    def path(self, base: str, tip: str) -> list[Element]:
        """The joints from ``base`` down to ``tip``."""
        chain, n = [], tip
        while n != base:
            if n not in self.parent_joint:
                raise ModelError(f"{self.src}: tip link {tip!r} is not below base link {base!r}")
            chain.append(self.joints[self.parent_joint[n]])
            n = self.parent(n)
        return chain[::-1]


def _listing(names: list[str], limit: int = 20) -> str:
    shown = ", ".join(names[:limit])
    return shown + (f", ... ({len(names) - limit} more)" if len(names) > limit else "")


def _end(el: Element, tag: str) -> str:
    """The link named by joint ``el``'s ``<parent>`` or ``<child>`` (checked when the tree was read)."""
    e = el.find(tag)
    assert e is not None
    return str(e.get("link"))


TOOL0 = "tool0"
"""The ROS-Industrial tool flange link: a file that has it (below ``base_link``) implies the chain
``base_link`` -> ``tool0`` when no ``tip_link`` is given."""


def _default_tip(tree: _Tree, base: str) -> tuple[str, str]:
    """The tip when none is given, by the tree's shape (:func:`robotcal.io._xml.default_tip`), and a note.

    A real choice (several arms or legs) raises, naming the candidate ends and ``tip_link=``.
    """
    src = tree.src
    below = tree.below(base)
    moving = {n: n != base and tree.joints[tree.parent_joint[n]].get("type") != "fixed" for n in below}
    parent = {n: tree.parent(n) for n in below if n != base}

    def refuse(what: str) -> ModelError:
        return ModelError(f"{src}: below {base!r}, {what}; pass tip_link= to choose the chain")

    follower = {n: n != base and tree.joints[tree.parent_joint[n]].find("mimic") is not None for n in below}
    choice = default_tip(tree.children, parent, moving, base, refuse=refuse, follower=follower)
    chain = [j for j in tree.path(base, choice.tip) if j.get("type") != "fixed"]
    k = follower_tail([j.find("mimic") is not None for j in chain])
    notes = [choice.note] if choice.note else []
    if 0 < k < len(chain):  # coupled joints at the end of the only chain: a gripper's
        tip = _end(chain[-k], "parent")
        notes.append(f"mimic joint(s) {', '.join(str(j.get('name')) for j in chain[-k:])} at its end left out")
        chain = chain[:-k]
    else:
        tip = choice.tip
    if chain and gripper_named(f"{chain[-1].get('name')} {_end(chain[-1], 'child')}"):
        notes.append(
            f"its last joint {chain[-1].get('name')!r} is named like a gripper's: pass "
            f"tip_link={_end(chain[-1], 'parent')!r} to end the arm before it"
        )
    return tip, "; ".join(notes)


def read_urdf(
    path: str | Path,
    base_link: str | None = None,
    tip_link: str | None = None,
    *,
    repair_inertia: bool = False,
    kinematic: bool = False,
) -> RobotModel:
    """Load the chain from ``base_link`` to ``tip_link`` of a URDF file.

    Parameters
    ----------
    path : str or Path
    base_link : str, optional
        Default: the root link (the one that is no joint's child).
    tip_link : str, optional
        Default: ``tool0`` when the file has it (and the base, then, ``base_link`` when ``tool0``
        is below it: the ROS-Industrial convention); else the chain that the tree's shape implies
        (:func:`robotcal.io._xml.default_tip`: side branches such as a gripper's fingers and
        mimic joints at the end are left out). A :class:`~robotcal.core._errors.RobotcalNote`
        says which chain was chosen and why; several arms or legs are an error naming them.
    repair_inertia : bool
        Make physically invalid inertials of the chain's links consistent (with a
        :class:`~robotcal.core._errors.RobotcalWarning` naming the link) instead of raising.
    kinematic : bool
        The caller uses the kinematics only: physically invalid inertials are kept as given,
        with a warning naming the link, instead of raising (``repair_inertia`` wins).

    Returns
    -------
    RobotModel
        ``urdf`` joint rows; the base transform is the identity (the world frame is the base
        link's) and the tool transform the fixed joints after the last moving joint. A mimic
        joint of the chain follows its leader (``Joint.mimic``; its offset is the row's joint
        offset); mimic joints outside the chain are ignored. ``continuous`` joints are unlimited.

    Raises
    ------
    ModelError
        Naming the file and the element: unreadable XML, entities, refused names (see
        :data:`robotcal.model._robot.NAME_REFUSED`), duplicate links or joints, a link with two
        parents, a cycle, unknown links, several tips, unsupported joint types, malformed or
        out-of-range numbers, invalid inertias, a mimic joint whose leader is not in the chain.
    """
    src = str(p := Path(path))
    root, rname = _robot_element(p)
    tree = _Tree(root, src)
    base_link, tip_link = _chain_ends(tree, base_link, tip_link)
    chain = tree.path(base_link, tip_link)
    rows, tool = _rows(tree, chain, inertia_rule(repair_inertia, kinematic))
    if not rows:
        raise ModelError(f"{src}: no moving joint between {base_link!r} and {tip_link!r}")
    _check_leaders(tree, chain, rows, base_link, tip_link)
    try:
        model = RobotModel(
            name=rname, joints=tuple(rows), tool=tool, description=f"URDF {p.name}, chain {base_link} -> {tip_link}"
        )
    except ModelError as e:
        raise ModelError(f"{src}: {e}") from None
    return with_read_drive(model, _dynamics(src, chain, [j.name for j in rows]))


def _dynamics(src: str, chain: list[Element], rows: list[str]) -> dict[str, float]:
    """The moving joints' ``<dynamics damping friction>`` as ``fv{i}``, ``fc{i}`` of row i (N m s/rad, N m; N s/m,
    N); a fixed joint's, which no row holds, are left out with one warning naming the joint and the values."""
    out: dict[str, float] = {}
    lost = []
    for el in chain:
        dyn, name = el.find("dynamics"), str(el.get("name"))
        if dyn is None:
            continue
        where = f"{src}: joint {name!r} dynamics"
        fv, fc = (float(_floats(dyn.get(k), 1, f"{where} {k}", (0.0,), MAX_MASS)[0]) for k in ("damping", "friction"))
        if name in rows:
            out |= {f"fv{rows.index(name) + 1}": fv, f"fc{rows.index(name) + 1}": fc}
        elif fv or fc:
            lost.append(f"{name!r} (damping {fv:.6g}, friction {fc:.6g})")
    if lost:
        warnings.warn(
            RobotcalWarning(
                f"{src}: <dynamics> of fixed joint(s) {', '.join(lost)} left out: no moving joint holds it"
            ),
            stacklevel=4,  # read_urdf's caller
        )
    return out


def _robot_element(p: Path) -> tuple[Any, str]:
    """The ``<robot>`` element of a URDF file and the robot's name (default: the file's stem)."""
    root = parse_xml(p, "URDF")
    if root.tag != "robot":
        raise ModelError(f"{p}: the root element is <{root.tag}>, not <robot>")
    rname = root.get("name") or p.stem
    check_name(rname, f"{p}: robot", spaces=True)
    return root, rname


def _chain_ends(tree: _Tree, base_link: str | None, tip_link: str | None) -> tuple[str, str]:
    """The base link (default: the only root) and the tip link (default: see :func:`_default_tip`).

    A chain chosen for the caller (``tool0``, a side branch or gripper left out) is stated by a
    :class:`~robotcal.core._errors.RobotcalNote`.
    """
    src = tree.src
    roots = [n for n in tree.links if n not in tree.parent_joint]
    for label, name in (("base", base_link), ("tip", tip_link)):
        if name is not None and name not in tree.links:
            raise ModelError(
                f"{src}: {label} link {name!r} is not in the file (links: {_listing(list(tree.links))}); "
                f"pass {label}_link= with one of them"
            )
    note = ""
    if tip_link is None and TOOL0 in tree.links and (base_link is None or _is_below(tree, TOOL0, base_link)):
        if base_link is None and _is_below(tree, TOOL0, "base_link"):
            base_link = "base_link"
        tip_link, note = TOOL0, "the ROS-Industrial base_link -> tool0 convention"
    if base_link is None:
        if len(roots) != 1:
            raise ModelError(f"{src}: {len(roots)} root links ({_listing(roots)}); pass base_link=")
        base_link = roots[0]
    if tip_link is None:
        tip_link, note = _default_tip(tree, base_link)
    if note:
        n = sum(j.get("type") != "fixed" for j in tree.path(base_link, tip_link))
        warnings.warn(
            RobotcalNote(
                f"{src}: chain {base_link} -> {tip_link} ({n} moving joints): {note}; tip_link= chooses another"
            ),
            stacklevel=4,  # read_urdf's caller
        )
    return base_link, tip_link


def _is_below(tree: _Tree, link: str, base: str) -> bool:
    """Whether ``link`` is ``base`` or below it."""
    while link != base:
        if link not in tree.parent_joint:
            return False
        link = tree.parent(link)
    return True


def _rows(tree: _Tree, chain: list[Element], repair: InertiaRule) -> tuple[list[Joint], NDArray[np.float64]]:
    """The ``urdf`` rows of the chain's moving joints, and the tool transform (the fixed joints after the last).

    A fixed joint folds into the next moving joint's origin, and its child link's mass into the
    moving link before it.
    """
    src = tree.src
    rows: list[Joint] = []
    pending = np.eye(4)  # fixed transforms since the last moving joint
    body_parts: list[tuple[float, NDArray, NDArray]] = []
    for el in chain:
        name, jtype = el.get("name"), el.get("type")
        where = f"{src}: joint {name!r}"
        T = _origin(el.find("origin"), where)
        child_name = _end(el, "child")
        part = _inertial(tree.links[child_name], f"{src}: link {child_name!r}", repair)
        if jtype == "fixed":
            pending = pending @ T
            if part is not None and rows:
                body_parts.append(move_inertial(part, pending))
            continue
        if jtype not in _MOVING:
            raise ModelError(f"{where}: type {jtype!r} is not supported (revolute, continuous, prismatic, fixed)")
        if rows:
            rows[-1] = _with_inertial(rows[-1], body_parts)
        rows.append(_moving_row(el, jtype, where, pending @ T, child_name))
        pending = np.eye(4)
        body_parts = [part] if part is not None else []
    if rows:
        rows[-1] = _with_inertial(rows[-1], body_parts)
    return rows, pending


def _moving_row(el: Element, jtype: str, where: str, origin: NDArray[np.float64], child: str) -> Joint:
    """The row of a revolute, continuous or prismatic joint whose origin (4, 4) is ``origin``."""
    axis_el = el.find("axis")
    axis = _floats(axis_el.get("xyz") if axis_el is not None else None, 3, f"{where} axis", (1.0, 0.0, 0.0), 1e6)
    if np.linalg.norm(axis) < 1e-12:
        raise ModelError(f"{where}: axis is zero")
    fields = {"theta": 0.0, "d": 0.0, **_mimic(el, jtype, where)}
    return Joint(
        name=str(el.get("name")),
        a=0.0,
        alpha=0.0,
        type=_MOVING[jtype],
        convention="urdf",
        limits=_limits(el, jtype, where),
        origin=tuple(origin.ravel()),
        axis=tuple(axis),
        link=child,
        **fields,
    )


def _check_leaders(tree: _Tree, chain: list[Element], rows: list[Joint], base_link: str, tip_link: str) -> None:
    """Refuse a mimic joint whose leader is not a moving joint of the chain, saying where the leader is."""
    in_chain = {j.name for j in rows}
    for j in rows:
        if j.mimic is not None and j.mimic.joint not in in_chain:
            where = (
                "is a fixed joint of the chain"
                if j.mimic.joint in {e.get("name") for e in chain}
                else ("is in the file but not in the chain" if j.mimic.joint in tree.joints else "is not in the file")
            )
            raise ModelError(
                f"{tree.src}: joint {j.name!r} mimics joint {j.mimic.joint!r}, which {where} "
                f"{base_link!r} -> {tip_link!r}; choose base_link= and tip_link= so that both are in it"
            )


def _limits(el: Element, jtype: str, where: str) -> tuple[float, float]:
    """Joint limits: the file's; none (infinite) for continuous joints and joints without <limit>."""
    lim = el.find("limit")
    if jtype == "continuous" or lim is None:
        return (-np.inf, np.inf)
    lo = float(_floats(lim.get("lower"), 1, f"{where} limit lower", (0.0,), np.inf)[0])
    hi = float(_floats(lim.get("upper"), 1, f"{where} limit upper", (0.0,), np.inf)[0])
    if not lo < hi:
        raise ModelError(f"{where}: limit lower {lo:g} is not below upper {hi:g} (absent values are 0 in URDF)")
    return (-np.inf if lo < -UNLIMITED else lo, np.inf if hi > UNLIMITED else hi)


def _mimic(el: Element, jtype: str, where: str) -> dict[str, Any]:
    """``mimic=`` and the joint offset (``theta`` or ``d``) of a <mimic> element, or nothing."""
    m = el.find("mimic")
    if m is None:
        return {}
    leader = m.get("joint")
    if not leader:
        raise ModelError(f"{where}: <mimic> needs joint=...")
    mult = float(_floats(m.get("multiplier"), 1, f"{where} mimic multiplier", (1.0,), 1e6)[0])
    off = float(_floats(m.get("offset"), 1, f"{where} mimic offset", (0.0,), MAX_LENGTH)[0])
    return {"mimic": Mimic(leader, mult), ("theta" if _MOVING[jtype] == "revolute" else "d"): off}


def _with_inertial(j: Joint, parts: list[tuple[float, NDArray, NDArray]]) -> Joint:
    from dataclasses import replace

    inertial = merge_inertials(parts)
    return replace(j, inertial=inertial) if inertial is not None else j


# ----------------------------------------------------------------------------- writing


def _fmt(v: Any) -> str:
    return " ".join(f"{float(x):.17g}" for x in np.atleast_1d(v))


def _origin_el(parent: Element, T: NDArray[np.float64]) -> None:
    SubElement(parent, "origin", xyz=_fmt(T[:3, 3]), rpy=_fmt(matrix_to_rpy(T[:3, :3])))


def _unique(name: str, taken: set[str]) -> str:
    out, k = name, 1
    while out in taken:
        k += 1
        out = f"{name}_{k}"
    taken.add(out)
    return out


def urdf_string(model: RobotModel) -> str:
    """The URDF document of ``model`` (any convention); its kinematics equal the model's.

    Built with :mod:`xml.etree.ElementTree`, so every name is escaped. Link ``link{i}`` follows joint i; a
    fixed joint ``tool_joint`` carries the tool frame to the link ``tool``; the base transform is the first
    joint's parent offset from ``base_link``. Unlimited revolute joints are ``continuous``; a mimic joint keeps
    its ``<mimic>`` (its offset is folded into the origin). Generated joint names that a model joint already
    uses get a ``_2`` suffix. Encoder gains, armatures, offsets and coupled motors cannot be expressed: a
    :class:`~robotcal.core._errors.RobotcalWarning` names them (``fv``, ``fc``: ``<dynamics damping friction>``).
    """
    warn_gains(model, "URDF")
    warn_losses(model, "URDF")
    robot = Element("robot", name=model.name)
    SubElement(robot, "link", name="base_link")
    taken = set(model.joint_names) | {j.name for j in model.joints}
    prev_post, parent = np.array(model.base), "base_link"
    drive = joint_friction(model)  # fv, fc as <dynamics damping friction>; fo and Ia have no URDF element
    for i, j in enumerate(model.joints, start=1):
        pre, post, axis = j.row.split()
        lo, hi = j.limits
        unlimited = not (np.isfinite(lo) or np.isfinite(hi))  # a half-open range is a limit at one end
        jtype = ("continuous" if unlimited else "revolute") if j.revolute else "prismatic"
        je = SubElement(robot, "joint", name=j.name, type=jtype)
        SubElement(je, "parent", link=parent)
        SubElement(je, "child", link=f"link{i}")
        _origin_el(je, prev_post @ pre)
        SubElement(je, "axis", xyz=_fmt(axis))
        if jtype == "continuous":
            SubElement(je, "limit", effort="1000", velocity="10")
        elif not unlimited:
            big = 1e16  # a half-open range: read back as unlimited at that end
            SubElement(
                je,
                "limit",
                lower=f"{lo if np.isfinite(lo) else -big:.17g}",
                upper=f"{hi if np.isfinite(hi) else big:.17g}",
                effort="1000",
                velocity="10",
            )
        if drive is not None and drive[i - 1, :2].any():
            SubElement(je, "dynamics", damping=f"{drive[i - 1, 0]:.17g}", friction=f"{drive[i - 1, 1]:.17g}")
        if j.mimic is not None:
            SubElement(je, "mimic", joint=j.mimic.joint, multiplier=f"{j.mimic.multiplier:.17g}", offset="0")
        le = SubElement(robot, "link", name=f"link{i}")
        if j.inertial is not None:
            _inertial_el(le, j.inertial, post)
        prev_post, parent = post, f"link{i}"
    te = SubElement(robot, "joint", name=_unique("tool_joint", taken), type="fixed")
    SubElement(te, "parent", link=parent)
    SubElement(te, "child", link="tool")
    _origin_el(te, prev_post @ np.array(model.tool))
    SubElement(robot, "link", name="tool")
    for k, m in enumerate(model.markers, start=2):  # further markers, fixed to the tool
        me = SubElement(robot, "joint", name=_unique(f"marker{k}_joint", taken), type="fixed")
        SubElement(me, "parent", link="tool")
        SubElement(me, "child", link=f"marker{k}")
        SubElement(me, "origin", xyz=_fmt(m), rpy="0 0 0")
        SubElement(robot, "link", name=f"marker{k}")
    indent(robot)
    return '<?xml version="1.0"?>\n' + tostring(robot, encoding="unicode") + "\n"


def _inertial_el(link: Element, inertial: Any, post: NDArray[np.float64]) -> None:
    """The ``<inertial>`` of a link whose frame is ``post`` (4, 4) in the joint's: the centre of mass, mass and
    inertia, the inertia axes those of the link's frame."""
    c = post @ np.append(np.array(inertial.com), 1.0)
    ie = SubElement(link, "inertial")
    SubElement(ie, "origin", xyz=_fmt(c[:3]), rpy=_fmt(matrix_to_rpy(post[:3, :3])))
    SubElement(ie, "mass", value=f"{inertial.mass:.17g}")
    names = ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")
    SubElement(ie, "inertia", {k: f"{v:.17g}" for k, v in zip(names, inertial.inertia)})

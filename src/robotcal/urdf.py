"""URDF in and out: the kinematic chain of a URDF file, and a calibrated robot as URDF.

Reading takes the chain from a base link to a tip link. Revolute, continuous and prismatic
joints become ``urdf`` rows of a :class:`~robotcal.robot.RobotModel` (origin, axis); fixed
joints are folded into the next joint's origin (or, after the last joint, into the tool
transform). Meshes, visuals and collisions are never opened, so a URDF whose ``package://``
meshes are absent still loads. The XML is parsed with :mod:`defusedxml`, which refuses entity
expansion and external references.

The parameters of a URDF model are the joint-origin placement errors (``x{i}``, ``y{i}``,
``z{i}``, ``rx{i}``, ``ry{i}``, ``rz{i}``) and joint offsets (``theta{i}`` or ``d{i}``); the
identification reduces them to their identifiable base set.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any
from xml.etree.ElementTree import Element

import numpy as np
from numpy.typing import NDArray

from robotcal._formats import merge_inertials, move_inertial, parse_xml
from robotcal.errors import ModelError
from robotcal.kinematics import row_at_zero
from robotcal.robot import Joint, RobotModel
from robotcal.transforms import matrix_to_rpy, rpy_to_matrix, xyz_rpy_to_matrix

_MOVING = {"revolute": "revolute", "continuous": "revolute", "prismatic": "prismatic"}


def _floats(text: str | None, n: int, where: str, default: tuple[float, ...]) -> NDArray[np.float64]:
    if text is None:
        return np.array(default, dtype=float)
    try:
        vals = np.array([float(v) for v in text.split()], dtype=float)
    except ValueError:
        raise ModelError(f"{where}: expected {n} numbers, got {text!r}") from None
    if vals.shape != (n,) or not np.all(np.isfinite(vals)):
        raise ModelError(f"{where}: expected {n} finite numbers, got {text!r}")
    return vals


def _origin(el: Element | None, where: str) -> NDArray[np.float64]:
    if el is None:
        return np.eye(4)
    xyz = _floats(el.get("xyz"), 3, f"{where} origin xyz", (0.0, 0.0, 0.0))
    rpy = _floats(el.get("rpy"), 3, f"{where} origin rpy", (0.0, 0.0, 0.0))
    return xyz_rpy_to_matrix(xyz, rpy)


def _inertial(link: Element | None, where: str) -> tuple[float, NDArray[np.float64], NDArray[np.float64]] | None:
    """(mass, com (3,), inertia (3, 3) about the com in link axes) of a link, or None."""
    if link is None:
        return None
    el = link.find("inertial")
    if el is None:
        return None
    T = _origin(el.find("origin"), f"{where} inertial")
    m_el, i_el = el.find("mass"), el.find("inertia")
    if m_el is None or i_el is None:
        raise ModelError(f"{where}: inertial needs <mass> and <inertia>")
    mass = float(_floats(m_el.get("value"), 1, f"{where} mass", (0.0,))[0])
    names = ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")
    vals = [float(_floats(i_el.get(k), 1, f"{where} inertia {k}", (0.0,))[0]) for k in names]
    ixx, iyy, izz, ixy, ixz, iyz = vals
    I = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    R = T[:3, :3]
    return mass, T[:3, 3], R @ I @ R.T


def read_urdf(path: str | Path, base_link: str | None = None, tip_link: str | None = None) -> RobotModel:
    """Load the chain from ``base_link`` to ``tip_link`` of a URDF file.

    Parameters
    ----------
    path : str or Path
    base_link : str, optional
        Default: the root link (the one that is no joint's child).
    tip_link : str, optional
        Default: the only leaf link below the base; required when there are several.

    Returns
    -------
    RobotModel
        ``urdf`` joint rows; the base transform is the identity (the world frame is the base
        link's) and the tool transform the fixed joints after the last moving joint.

    Raises
    ------
    ModelError
        Naming the file and the element: unreadable XML, entities, unknown links, several
        tips, unsupported joint types, malformed numbers.
    """
    p = Path(path)
    root = parse_xml(p, "URDF")
    if root.tag != "robot":
        raise ModelError(f"{p}: the root element is <{root.tag}>, not <robot>")
    src = str(p)
    links = {el.get("name"): el for el in root.findall("link")}
    joints: dict[str, Element] = {}
    by_child: dict[str, Element] = {}
    for el in root.findall("joint"):
        name, jtype = el.get("name"), el.get("type")
        parent, child = el.find("parent"), el.find("child")
        if not name or parent is None or child is None:
            raise ModelError(f"{src}: a <joint> needs a name, <parent link=...> and <child link=...>")
        if el.find("mimic") is not None:
            raise ModelError(f"{src}: joint {name!r}: <mimic> joints are not supported")
        joints[name] = el
        by_child[child.get("link")] = el
    children: dict[str, list[str]] = {}
    for el in joints.values():
        children.setdefault(el.find("parent").get("link"), []).append(el.find("child").get("link"))
    roots = [n for n in links if n not in by_child]
    if base_link is None:
        if len(roots) != 1:
            raise ModelError(f"{src}: {len(roots)} root links ({', '.join(roots)}); pass the base link")
        base_link = roots[0]
    for label, name in (("base", base_link), ("tip", tip_link)):
        if name is not None and name not in links:
            raise ModelError(f"{src}: {label} link {name!r} is not in the file (links: {', '.join(links)})")
    if tip_link is None:
        leaves, stack = [], [base_link]
        while stack:
            n = stack.pop()
            kids = children.get(n, [])
            leaves += [] if kids else [n]
            stack += kids
        if len(leaves) != 1:
            raise ModelError(f"{src}: links below {base_link!r} end in {len(leaves)} tips ({', '.join(leaves)}); pass the tip link")
        tip_link = leaves[0]
    chain: list[Element] = []
    n = tip_link
    while n != base_link:
        if n not in by_child:
            raise ModelError(f"{src}: tip link {tip_link!r} is not below base link {base_link!r}")
        chain.append(by_child[n])
        n = by_child[n].find("parent").get("link")
    chain.reverse()

    rows: list[Joint] = []
    pending = np.eye(4)  # fixed transforms since the last moving joint
    body_parts: list[tuple[float, NDArray, NDArray]] = []
    for el in chain:
        name, jtype = el.get("name"), el.get("type")
        where = f"{src}: joint {name!r}"
        T = _origin(el.find("origin"), where)
        child = links.get(el.find("child").get("link"))
        part = _inertial(child, f"{src}: link {el.find('child').get('link')!r}")
        if jtype == "fixed":
            pending = pending @ T
            if part is not None and rows:
                body_parts.append(move_inertial(part, pending))
            continue
        if jtype not in _MOVING:
            raise ModelError(f"{where}: type {jtype!r} is not supported (revolute, continuous, prismatic, fixed)")
        if rows:
            rows[-1] = _with_inertial(rows[-1], body_parts)
        axis = _floats(el.find("axis").get("xyz") if el.find("axis") is not None else None, 3, f"{where} axis", (1.0, 0.0, 0.0))
        if np.linalg.norm(axis) < 1e-12:
            raise ModelError(f"{where}: axis is zero")
        lim = el.find("limit")
        if jtype == "continuous" or lim is None:
            limits = (-np.pi, np.pi) if _MOVING[jtype] == "revolute" else (-1.0, 1.0)
        else:
            lo = float(_floats(lim.get("lower"), 1, f"{where} limit lower", (0.0,))[0])
            hi = float(_floats(lim.get("upper"), 1, f"{where} limit upper", (0.0,))[0])
            if not lo < hi:
                raise ModelError(f"{where}: limit lower {lo} is not below upper {hi}")
            limits = (lo, hi)
        rows.append(Joint(name=name, theta=0.0, d=0.0, a=0.0, alpha=0.0, type=_MOVING[jtype], convention="urdf",
                          limits=limits, origin=tuple((pending @ T).ravel()), axis=tuple(axis)))
        pending = np.eye(4)
        body_parts = [part] if part is not None else []
    if not rows:
        raise ModelError(f"{src}: no moving joint between {base_link!r} and {tip_link!r}")
    rows[-1] = _with_inertial(rows[-1], body_parts)
    name = root.get("name") or p.stem
    return RobotModel(name=name, joints=tuple(rows), tool=pending,
                      description=f"URDF {p.name}, chain {base_link} -> {tip_link}")


def _with_inertial(j: Joint, parts: list[tuple[float, NDArray, NDArray]]) -> Joint:
    from dataclasses import replace

    inertial = merge_inertials(parts)
    return replace(j, inertial=inertial) if inertial is not None else j


# ----------------------------------------------------------------------------- writing


def _row_split(j: Joint) -> tuple[NDArray[np.float64], NDArray[np.float64], tuple[float, float, float]]:
    """(pre, post, axis): the row is pre @ Motion(axis, q) @ post with the motion through pre's origin."""
    A0 = row_at_zero(j)
    if j.convention == "urdf":
        p = np.array(j.axis_point)
        pre = j.origin_matrix @ xyz_rpy_to_matrix(p, (0, 0, 0))
        return pre, np.linalg.inv(pre) @ A0, j.axis
    if j.convention == "mdh":  # RotZ(q) / TransZ(q) commute with the row's end
        return A0, np.eye(4), (0.0, 0.0, 1.0)
    pre = np.eye(4)  # standard DH: the joint moves first, about/along z of the previous frame
    pre[:3, :3] = rpy_to_matrix((0.0, 0.0, j.theta))
    if not j.revolute:
        pre[:3, 3] = pre[:3, :3] @ np.array([0.0, 0.0, j.d])
    return pre, np.linalg.inv(pre) @ A0, (0.0, 0.0, 1.0)


def _fmt(v: Any) -> str:
    return " ".join(f"{float(x):.17g}" for x in np.atleast_1d(v))


def _origin_xml(T: NDArray[np.float64]) -> str:
    return f'<origin xyz="{_fmt(T[:3, 3])}" rpy="{_fmt(matrix_to_rpy(T[:3, :3]))}"/>'


def urdf_string(model: RobotModel) -> str:
    """The URDF document of ``model`` (any convention); its kinematics equal the model's.

    Link ``link{i}`` follows joint i; a fixed joint ``tool_joint`` carries the tool frame to the
    link ``tool``; the base transform is the first joint's parent offset from ``base_link``.
    """
    out = ['<?xml version="1.0"?>', f'<robot name="{model.name}">', '  <link name="base_link"/>']
    prev_post, parent = np.array(model.base), "base_link"
    for i, j in enumerate(model.joints, start=1):
        pre, post, axis = _row_split(j)
        jtype = "revolute" if j.revolute else "prismatic"
        out.append(f'  <joint name="{j.name}" type="{jtype}">')
        out.append(f"    <parent link=\"{parent}\"/>\n    <child link=\"link{i}\"/>")
        out.append(f"    {_origin_xml(prev_post @ pre)}")
        out.append(f'    <axis xyz="{_fmt(axis)}"/>')
        out.append(f'    <limit lower="{j.limits[0]:.17g}" upper="{j.limits[1]:.17g}" effort="1000" velocity="10"/>')
        out.append("  </joint>")
        out.append(f'  <link name="link{i}">')
        if j.inertial is not None:
            c = post @ np.append(np.array(j.inertial.com), 1.0)
            ixx, iyy, izz, ixy, ixz, iyz = j.inertial.inertia
            out.append("    <inertial>")
            out.append(f'      <origin xyz="{_fmt(c[:3])}" rpy="{_fmt(matrix_to_rpy(post[:3, :3]))}"/>')
            out.append(f'      <mass value="{j.inertial.mass:.17g}"/>')
            out.append(f'      <inertia ixx="{ixx:.17g}" iyy="{iyy:.17g}" izz="{izz:.17g}" ixy="{ixy:.17g}" ixz="{ixz:.17g}" iyz="{iyz:.17g}"/>')
            out.append("    </inertial>")
        out.append("  </link>")
        prev_post, parent = post, f"link{i}"
    out.append('  <joint name="tool_joint" type="fixed">')
    out.append(f"    <parent link=\"{parent}\"/>\n    <child link=\"tool\"/>")
    out.append(f"    {_origin_xml(prev_post @ np.array(model.tool))}")
    out.append("  </joint>")
    out.append('  <link name="tool"/>')
    for k, m in enumerate(model.markers, start=2):  # further markers, fixed to the tool
        out.append(f'  <joint name="marker{k}_joint" type="fixed">')
        out.append(f'    <parent link="tool"/>\n    <child link="marker{k}"/>')
        out.append(f'    <origin xyz="{_fmt(m)}" rpy="0 0 0"/>')
        out.append("  </joint>")
        out.append(f'  <link name="marker{k}"/>')
    out.append("</robot>")
    return "\n".join(out) + "\n"


"""Helpers shared by the URDF and MJCF readers: safe XML parsing, gripper joints, merging mass properties."""

from __future__ import annotations

import os
import stat
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Generic, TypeVar
from xml.etree.ElementTree import Element

import defusedxml.ElementTree as SafeET
import numpy as np
from defusedxml import DefusedXmlException
from numpy.typing import NDArray

from robotcal.core import Limits, ModelError, current_limits, read_bounded
from robotcal.model import Inertial

GRIPPER_WORDS = ("finger", "gripper", "knuckle", "jaw", "claw")
"""Joint or link names containing one of these (any case) look like a gripper's. A name never
shapes the chain (that is judged by the joint's role in the tree, see :func:`default_tip`); an
automatic chain whose last joint is named so gets a note saying how to end the arm before it."""

SIDE_JOINTS = 2
"""A leaf branch of at most this many moving joints beside a sibling is a side branch (a gripper's
finger, a head on a torso link): an automatic chain leaves it out (:func:`default_tip`)."""


N = TypeVar("N", str, int)
"""A node of a robot tree: a URDF link's name or an MJCF body's id."""


@dataclass(frozen=True)
class TipChoice(Generic[N]):
    """The end of an automatic chain (:func:`default_tip`).

    Attributes
    ----------
    tip : str
        The tip node (URDF link or MJCF body).
    arm_end : str
        The last node reached by a moving joint of the chain, or where the side branches leave it.
    side : tuple of str
        The first node of each side branch left out (its joint moves it).
    note : str
        What was chosen and why, for a :class:`~robotcal.core._errors.RobotcalNote` ("" when the
        tree is a single chain that needs no word).
    """

    tip: N
    arm_end: N
    side: tuple[N, ...]
    note: str


def _depths(children: Mapping[N, Sequence[N]], weight: Mapping[N, int], base: N) -> dict[N, int]:
    """The largest sum of ``weight`` on a path from each node below ``base`` down to a leaf (no recursion)."""
    order, stack = [], [base]
    while stack:
        n = stack.pop()
        order.append(n)
        stack.extend(children.get(n, ()))
    depth: dict[N, int] = {}
    for n in reversed(order):
        depth[n] = max((weight[c] + depth[c] for c in children.get(n, ())), default=0)
    return depth


def _leaves(children: Mapping[N, Sequence[N]], node: N, skip: set[N]) -> list[N]:
    out, stack = [], [node]
    while stack:
        n = stack.pop()
        kids = [c for c in children.get(n, ()) if c not in skip]
        if not kids:
            out.append(n)
        stack.extend(reversed(kids))
    return out


def _path_up(parent: Mapping[N, N], node: N, base: N) -> list[N]:
    out = [node]
    while node != base:
        node = parent[node]
        out.append(node)
    return out


def default_tip(
    children: Mapping[N, Sequence[N]],
    parent: Mapping[N, N],
    moving: Mapping[N, bool],
    base: N,
    *,
    refuse: Callable[[str], Exception],
    follower: Mapping[N, bool] | None = None,
    bearing: Callable[[N], bool] | None = None,
    label: Callable[[N], str] = repr,
) -> TipChoice[N]:
    """The tip of the chain that a robot tree implies below ``base``, judged by the joints' roles.

    From ``base`` down, a node with one branch that holds moving joints continues into it. Where
    several branches leave one node, a branch of at most :data:`SIDE_JOINTS` independent moving
    joints, or of fewer than the chain has above it, is a side branch (a gripper's fingers, a
    hand's, a head): when one branch is longer, the chain continues into it and the side branches
    are left out; when all are side branches after at least one joint of the chain, the arm ends
    there (a gripper or hand). Two or more longer branches are a real choice
    (two arms, legs): ``refuse(candidates)`` is raised, naming their ends, unless ``bearing``
    holds for exactly one of them (an MJCF's only site-bearing end effector), which is taken.
    Below the arm's end, only fixed nodes remain: the tip is their only leaf, or the deepest node
    that all their leaves share.

    Parameters
    ----------
    children, parent : mapping
        The tree's nodes (link or body names): children by node, parent by node.
    moving : mapping of str to bool
        Whether the joint into each node (but ``base``) is a moving one.
    base : str
    refuse : callable
        ``refuse(message)`` is the error of a real choice; the message names the candidate ends.
    follower : mapping of str to bool, optional
        Whether the joint into a node follows another (mimic, joint equality): it moves, but
        adds no joint to a branch's length.
    bearing : callable, optional
        ``bearing(node)``: the node's subtree holds the tool frame (an MJCF site).
    label : callable
        A node's name in messages (default ``repr``).
    """
    weight = {n: int(moving[n] and not (follower or {}).get(n, False)) for n in moving}
    n, side, notes = _arm_end(children, parent, moving, base, weight, (refuse, follower, bearing, label))
    tip = _fixed_tip(children, parent, n, set(side), base)
    leaves = _leaves(children, n, set(side))
    if len(leaves) > 1:  # several fixed frames below the arm's end: the tool frame is where they branch
        shown = ", ".join(label(x) for x in leaves[:6]) + (", ..." if len(leaves) > 6 else "")
        notes.append(f"the tool frame is {label(tip)}, which the fixed frames {shown} below the arm's end share")
    if side:
        notes.insert(0, f"side branch(es) at {', '.join(label(c) for c in side)} left out")
    return TipChoice(tip, n, tuple(side), "; ".join(notes))


def _arm_end(
    children: Mapping[N, Sequence[N]],
    parent: Mapping[N, N],
    moving: Mapping[N, bool],
    base: N,
    weight: Mapping[N, int],
    how: tuple[Callable[[str], Exception], Mapping[N, bool] | None, Callable[[N], bool] | None, Callable[[N], str]],
) -> tuple[N, list[N], list[str]]:
    """The walk of :func:`default_tip` from ``base`` down to the arm's last moving joint: that node, the side
    branches left out and the notes (``how``: its ``refuse``, ``follower``, ``bearing`` and ``label``)."""
    refuse, follower, bearing, label = how
    depth = _depths(children, weight, base)
    motion = _depths(children, {n: int(v) for n, v in moving.items()}, base)
    n, joints = base, 0
    side: list[N] = []
    notes: list[str] = []
    while True:
        branches = [c for c in children.get(n, ()) if moving[c] or motion[c] > 0]
        if not branches:
            break
        d = {c: weight[c] + depth[c] for c in branches}
        long = [c for c in branches if d[c] > SIDE_JOINTS and d[c] >= joints]  # else: a side branch
        if len(branches) == 1:
            nxt = branches[0]
        elif not long and joints > 0:  # the arm ends here: a gripper's fingers, a hand
            side += branches
            notes.append(
                f"the arm ends at {label(n)}, where {len(branches)} branches shorter than the arm leave (a gripper or hand)"
            )
            break
        elif len(long) == 1:
            nxt = long[0]
            side += [c for c in branches if c != nxt]
        else:
            nxt, note = _among(children, parent, base, n, long or branches, d, refuse, bearing, label, moving, follower)
            side += [c for c in branches if c != nxt]
            notes.append(note)
        joints += weight[nxt]
        n = nxt
    return n, side, notes


def _among(
    children: Mapping[N, Sequence[N]],
    parent: Mapping[N, N],
    base: N,
    n: N,
    cands: list[N],
    d: Mapping[N, int],
    refuse: Callable[[str], Exception],
    bearing: Callable[[N], bool] | None,
    label: Callable[[N], str],
    moving: Mapping[N, bool],
    follower: Mapping[N, bool] | None,
) -> tuple[N, str]:
    """The one of several long branches leaving ``n`` that alone bears the tool frame, and a note; else refused."""
    ends = [_branch_tip(children, parent, moving, follower, c, base) for c in cands]
    held = [c for c in cands if bearing is not None and bearing(c)]
    if len(held) == 1:
        k = cands.index(held[0])
        return held[0], f"of the {len(cands)} branches at {label(n)}, only the one to {label(ends[k])} has a site"
    raise refuse(
        f"{len(cands)} branches of {', '.join(f'{d[c]}' for c in cands)} moving joints leave {label(n)}, "
        f"ending in {', '.join(label(e) for e in ends)}"
    )


class _Choice(Exception):
    """A real choice inside a branch (the branch's tip is then its deepest leaf)."""


def _branch_tip(
    children: Mapping[N, Sequence[N]],
    parent: Mapping[N, N],
    moving: Mapping[N, bool],
    follower: Mapping[N, bool] | None,
    c: N,
    base: N,
) -> N:
    """Where the chain into branch ``c`` would end by the same rules (a gripper left out), else its deepest leaf."""
    try:
        return default_tip(children, parent, moving, c, refuse=_Choice, follower=follower).tip
    except _Choice:
        return max(_leaves(children, c, set()), key=lambda x: len(_path_up(parent, x, base)))


def _fixed_tip(children: Mapping[N, Sequence[N]], parent: Mapping[N, N], end: N, skip: set[N], base: N) -> N:
    """The only fixed leaf below the arm's end ``end``, or the deepest node all of them share."""
    leaves = _leaves(children, end, skip)
    if len(leaves) == 1:
        return leaves[0]
    paths = [_path_up(parent, x, end)[::-1] for x in leaves]
    tip = end
    for step in zip(*paths):
        if len(set(step)) != 1:
            break
        tip = step[0]
    return tip


def gripper_named(names: str) -> bool:
    """Whether a joint's and link's names (one string) contain one of :data:`GRIPPER_WORDS` (any case)."""
    return any(w in names.lower() for w in GRIPPER_WORDS)


def follower_tail(joints: Sequence[bool]) -> int:
    """How many joints at the end of a chain follow another (mimic or joint equality), base to tip."""
    n = 0
    for follower in reversed(joints):
        if not follower:
            break
        n += 1
    return n


def parse_xml(path: Path, kind: str, limits: Limits | None = None) -> Element:
    """Parse an XML file with defusedxml (no entity expansion, no external references), bounded.

    The file must be a regular file of at most ``max_model_bytes``, and its elements nest at
    most ``max_depth`` deep (:mod:`robotcal.core._safe_io`).

    Raises
    ------
    ModelError
        Naming the file: missing, not a regular file, unreadable, too large, too deep, unsafe
        or not XML.
    """
    lim = current_limits(limits)
    data = read_bounded(path, f"{kind} file", lim.max_model_bytes, limits=lim)
    try:
        root = SafeET.fromstring(data)
    except DefusedXmlException as e:
        raise ModelError(
            f"{path}: refused unsafe XML ({type(e).__name__}: entities and external references are not allowed)"
        ) from None
    except SafeET.ParseError as e:
        raise ModelError(f"{path}: not valid XML ({e})") from None
    stack = [(root, 1)]
    while stack:
        el, depth = stack.pop()
        if depth > lim.max_depth:
            raise ModelError(
                f"{path}: <{el.tag}> is nested {depth} elements deep, beyond the limit of {lim.max_depth}; "
                f"{lim.hint('max_depth')}"
            )
        stack.extend((child, depth + 1) for child in el)
    if kind == "MJCF":
        _check_mjcf_files(path, root, lim, path.parent, {path.resolve()})
    return root


def _check_mjcf_files(
    path: Path,
    root: Element,
    lim: Limits,
    base: Path,
    seen: set[Path],
    inherited: tuple[str, ...] = ("",),
    checked: set[Path] | None = None,
) -> None:
    """MuJoCo opens the files an MJCF names (``<include>``, textures, height fields, ...) itself:
    refuse any that exists but is not a regular file, and read every include within the limits.

    ``seen`` is the chain of includes (a cycle is refused), ``inherited`` the asset folders that
    the including files declared (they apply to an included file too) and ``checked`` the files
    already checked, so a file included many times is read once.
    """
    checked = set() if checked is None else checked
    dirs = tuple(
        dict.fromkeys(
            inherited
            + tuple(c.get(a) or "" for c in root.iter("compiler") for a in ("assetdir", "meshdir", "texturedir"))
        )
    )
    for el in root.iter():
        for attr, name in el.attrib.items():
            if not attr.startswith("file") or not name:
                continue
            for d in dirs:
                cand = base / d / name
                try:
                    st = os.stat(cand)
                except (OSError, ValueError):
                    continue
                if not stat.S_ISREG(st.st_mode):
                    raise ModelError(f"{path}: <{el.tag} {attr}={name!r}>: {cand} is not a regular file; refused")
            if el.tag == "include" and attr == "file":
                inc = base / name
                key = inc.resolve()
                if key in seen:
                    raise ModelError(f"{path}: <include file={name!r}> closes an include cycle")
                if len(seen) > lim.max_depth:
                    raise ModelError(f"{path}: more than {lim.max_depth} nested includes")
                if key in checked or not inc.exists():
                    continue
                checked.add(key)
                sub = parse_xml(inc, "MJCF include", lim)
                _check_mjcf_files(inc, sub, lim, base, seen | {key}, dirs, checked)


def merge_inertials(parts: list[tuple[float, NDArray[np.float64], NDArray[np.float64]]]) -> Inertial | None:
    """One rigid body's mass properties from several (mass, com (3,), inertia (3, 3) about the com), same frame.

    Parallel-axis theorem; None when no part has mass.
    """
    parts = [p for p in parts if p[0] > 0]
    if not parts:
        return None
    m = sum(p[0] for p in parts)
    c = sum((p[0] * p[1] for p in parts), np.zeros(3)) / m
    I = np.zeros((3, 3))
    for mi, ci, Ii in parts:
        d = ci - c
        I += Ii + mi * (np.dot(d, d) * np.eye(3) - np.outer(d, d))
    return Inertial(m, tuple(c), (I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]))


def move_inertial(part: tuple[float, NDArray, NDArray], T: NDArray[np.float64]) -> tuple[float, NDArray, NDArray]:
    """A (mass, com, inertia) part expressed in the frame that ``T`` (4, 4) maps it into."""
    m, c, I = part
    R = T[:3, :3]
    return m, T[:3, :3] @ c + T[:3, 3], R @ I @ R.T

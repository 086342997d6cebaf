"""Helpers shared by the URDF and MJCF readers: safe XML parsing, gripper joints, merging mass properties."""

from __future__ import annotations

import os
import stat
from collections.abc import Sequence
from pathlib import Path
from xml.etree.ElementTree import Element

import defusedxml.ElementTree as SafeET
import numpy as np
from defusedxml import DefusedXmlException
from numpy.typing import NDArray

from robotcal.core._errors import ModelError
from robotcal.core._safe_io import Limits, current_limits, read_bounded
from robotcal.model._robot import Inertial

GRIPPER_WORDS = ("finger", "gripper", "knuckle", "jaw", "claw")
"""Joint or link names containing one of these (any case) count as gripper joints: an automatic
chain (no ``tip_link``) never ends in them."""


def gripper_tail(joints: Sequence[tuple[str, bool]]) -> int:
    """How many joints at the end of a chain are gripper joints.

    Parameters
    ----------
    joints : sequence of (str, bool)
        The chain's moving joints, base to tip: the joint's and its link's names (one string),
        and whether the joint follows another (a mimic or joint equality). A follower, or a
        joint whose names contain one of :data:`GRIPPER_WORDS` (any case), is a gripper joint.
    """
    n = 0
    for words, follower in reversed(joints):
        if not follower and not any(w in words.lower() for w in GRIPPER_WORDS):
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

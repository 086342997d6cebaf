"""Helpers shared by the URDF and MJCF readers: safe XML parsing and merging mass properties."""

from __future__ import annotations

from pathlib import Path
from xml.etree.ElementTree import Element

import defusedxml.ElementTree as SafeET
import numpy as np
from defusedxml import DefusedXmlException
from numpy.typing import NDArray

from robotcal.errors import ModelError
from robotcal.robot import Inertial


def parse_xml(path: Path, kind: str) -> Element:
    """Parse an XML file with defusedxml (no entity expansion, no external references).

    Raises
    ------
    ModelError
        Naming the file: missing, unsafe or not XML.
    """
    try:
        return SafeET.fromstring(path.read_bytes())
    except FileNotFoundError:
        raise ModelError(f"{path}: no such {kind} file") from None
    except DefusedXmlException as e:
        raise ModelError(f"{path}: refused unsafe XML ({type(e).__name__}: entities and external references are not allowed)") from None
    except SafeET.ParseError as e:
        raise ModelError(f"{path}: not valid XML ({e})") from None


def merge_inertials(parts: list[tuple[float, NDArray[np.float64], NDArray[np.float64]]]) -> Inertial | None:
    """One rigid body's mass properties from several (mass, com (3,), inertia (3, 3) about the com), same frame.

    Parallel-axis theorem; None when no part has mass.
    """
    parts = [p for p in parts if p[0] > 0]
    if not parts:
        return None
    m = sum(p[0] for p in parts)
    c = sum(p[0] * p[1] for p in parts) / m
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



"""The set-up line of a truth file (``robotcal simulate --truth``): what the simulation put on the robot.

A truth file is the simulated robot as YAML (:meth:`robotcal.simulation.Study.truth_yaml`), after a
first comment line holding the set-up as JSON (:data:`SETUP_COMMENT`): the planes and the bar of a
set study, and the marker (``marker_m``, m, in the tool frame) that the simulation folded into the
truth's tool point. :func:`truth_setup` reads that line back, without MuJoCo, so that a command given
the truth file with ``--marker`` can say that its tool carries one already (a second one would be
added on top of it).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

SETUP_COMMENT = "# robotcal simulate set-up (truth; never read by the estimator):"
"""The first line of a truth file with a set-up (planes, a bar, a marker), followed by the set-up as JSON."""
MAX_SETUP_LINE = 1 << 20
"""The longest set-up line read, bytes (a line beyond is not a set-up)."""


def truth_setup(path: str | Path) -> dict[str, Any]:
    """The set-up of a truth file (its first line after :data:`SETUP_COMMENT`, as JSON), or ``{}`` for a file
    without one (any other robot file, or one that cannot be read: its reader says why)."""
    try:
        with open(path, "rb") as f:
            line = f.readline(MAX_SETUP_LINE)
    except OSError:
        return {}
    text = line.decode("utf-8", "replace")
    if not text.startswith(SETUP_COMMENT):
        return {}
    try:
        doc = json.loads(text[len(SETUP_COMMENT) :])
    except ValueError:
        return {}
    return doc if isinstance(doc, dict) else {}


def truth_marker(path: str | Path) -> tuple[float, float, float] | None:
    """The marker (m, tool frame) a truth file's tool point carries from its simulation, or None."""
    m = truth_setup(path).get("marker_m")
    if not isinstance(m, list) or len(m) != 3:
        return None
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in m):
        return None
    return (float(m[0]), float(m[1]), float(m[2]))

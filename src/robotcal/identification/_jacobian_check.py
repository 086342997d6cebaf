"""``identify(check_jacobian=True)``: every measurement model's ``jacobian`` against central finite
differences of its own ``residual``, at the start point, so that the author of a new measurement
type can test it.

Each column ``j`` of the parameters fitted is compared by its relative error
``|J_j - D_j| / max(|J_j|, |D_j|, floor)``, with ``D_j = -(r(phi + h_j e_j) - r(phi - h_j e_j)) / (2 h_j)``,
``h_j`` :data:`STEP` times the parameter's scale, and ``floor`` :data:`FLOOR` times the block's largest
column (a column that is zero both ways agrees). The worst column of all the blocks is reported:
its parameter, the block's measurement type and the error. Above :data:`TOLERANCE` it is an error.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robotcal.core import DataError
from robotcal.identification._problem import Problem

STEP = 1e-3
"""The finite-difference step, a fraction of each parameter's scale (nominal uncertainty)."""
TOLERANCE = 1e-4
"""The largest relative error of a column that agrees."""
FLOOR = 1e-8
"""Columns are compared relative to at least this fraction of the block's largest column."""


@dataclass(frozen=True, kw_only=True)
class JacobianCheck:
    """The worst column of the Jacobian check: parameter, measurement type, block number, relative error."""

    parameter: str
    kind: str
    block: int
    error: float
    tolerance: float = TOLERANCE

    def to_dict(self) -> dict[str, Any]:
        return {"parameter": self.parameter, "kind": self.kind, "block": self.block, "relative_error": self.error}


def _column_errors(problem: Problem, i: int, phi: NDArray[np.float64], idx: Sequence[int]) -> NDArray[np.float64]:
    """Relative error of every column ``idx`` of block ``i``'s Jacobian (k,)."""
    b = problem.blocks[i]
    m, chain = b.measurement, problem.chain
    _, Jr, Jn = m.jacobian(chain, phi, phi[b.nuisance])
    J = problem._columns(np.asarray(Jr, dtype=float), np.asarray(Jn, dtype=float), b.nuisance, idx)
    D = np.zeros_like(J)
    for c, j in enumerate(idx):
        e = np.zeros_like(phi)
        e[j] = STEP * problem.space.scales[j]
        up, down = phi + e, phi - e
        r_up, r_down = m.residual(chain, up, up[b.nuisance]), m.residual(chain, down, down[b.nuisance])
        D[:, :, c] = -(np.asarray(r_up) - np.asarray(r_down)) / (2 * e[j])
    norms = np.maximum(np.linalg.norm(J, axis=(0, 1)), np.linalg.norm(D, axis=(0, 1)))
    floor = FLOOR * max(float(norms.max(initial=0.0)), 1e-300)
    return np.asarray(np.linalg.norm(J - D, axis=(0, 1)) / np.maximum(norms, floor))


def check_jacobians(problem: Problem, phi: NDArray[np.float64], idx: Sequence[int]) -> JacobianCheck:
    """The worst column over every block at ``phi``; raises a DataError naming it above :data:`TOLERANCE`."""
    worst = JacobianCheck(parameter="", kind="", block=0, error=0.0)
    for i, b in enumerate(problem.blocks):
        err = np.where(np.isfinite(err := _column_errors(problem, i, phi, idx)), err, np.inf)
        c = int(np.argmax(err)) if err.size else 0
        if err.size and float(err[c]) >= worst.error:
            worst = JacobianCheck(
                parameter=problem.space.names[idx[c]], kind=b.measurement.kind, block=i, error=float(err[c])
            )
    if not worst.error <= TOLERANCE:
        raise DataError(
            f"check_jacobian: the jacobian of measurement type {worst.kind!r} (data block {worst.block}) disagrees "
            f"with central finite differences of its residual: column {worst.parameter} is off by "
            f"{worst.error:.3g} relative (tolerance {TOLERANCE:g})"
        )
    return worst

"""Is a calibration plausible? The data's scale against the robot's, before the fit; the fit against the robot, after.

A unit mistake (metres declared as millimetres) does not stop a least-squares fit: it converges to
a robot a thousand times smaller, with tiny residuals. Two checks stop it.

Before the fit, :func:`check_extent` compares the spatial extent of the data with what the nominal
model reaches at the same joint values:

* points and pose translations: the RMS distance of the measured points from their centroid
  against that of the nominal model's tool points (both are independent of where the device stands);
* ball-bar lengths (a bar of known length): the RMS measured length against the RMS nominal
  distance between the two poses' tool points.

Plane contacts hold no length (joint values and a plane label only), and the readings of a bar of
unknown length are changes of a few millimetres: neither has a scale to check. An extent ratio
below ``1 /`` :data:`EXTENT_RATIO` or above :data:`EXTENT_RATIO` is refused (:class:`DataError`)
with the unit the data most likely are in.

After the fit, :func:`check_fit` finds a result that must not be trusted (``implausible``):

* a length of the robot (link lengths and offsets, the tool point; not the device frame) that
  moved by more than :data:`LENGTH_CHANGE_FRACTION` of the robot's :func:`reach`: the message
  names the parameters and the probable unit mistake;
* residuals that no device's noise explains (:func:`residual_noise`, robust to the outliers a fit
  flags): above :data:`MAX_RESIDUAL_M` per axis, or above :data:`NOISE_FACTOR` times the noise the
  data declare (``meta["noise"]``) when also above :data:`MIN_MISFIT_M`: "the model does not fit
  these data", with what to check.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robotcal.core import LENGTH_UNITS, DataError
from robotcal.identification import IdentificationResult, measurement_model, type_kind
from robotcal.kinematics import forward_kinematics, link_frames
from robotcal.model import RobotModel

EXTENT_RATIO = 100.0
"""Data whose extent is below 1/100 or above 100 times what the nominal model reaches at the same
joint values are in another unit than declared (or are of another robot): refused before the fit."""
MIN_MODEL_EXTENT_M = 1e-3
"""Below this extent of the model's tool points (poses that barely move the tool) no ratio is formed."""
LENGTH_CHANGE_FRACTION = 0.2
"""A fitted robot length (link length or offset, tool point) that moved from its nominal value by more
than this fraction of the robot's :func:`reach` makes the result ``implausible``: manufacturing errors
are millimetres, a unit mistake is a factor of 10 to 1000."""
MAX_RESIDUAL_M = 5e-3
"""Per-axis residual noise (m) after calibration above which the model does not fit the data:
laser trackers, CMMs, motion capture and ball bars measure to well under a millimetre."""
NOISE_FACTOR = 10.0
"""Residual noise above this many times the noise the data declare (``meta["noise"]``), and above
:data:`MIN_MISFIT_M`, means the model does not fit the data."""
MIN_MISFIT_M = 2e-3
"""Residual noise (m, per axis) below which a fit is never called a misfit, whatever noise the data
declare: a partial parameter set (joint offsets and frames only) on a real arm leaves a millimetre or
two, and so do the errors no kinematic model holds (elasticity, heat)."""
UNIT_NAMES = {"m": "metres", "cm": "centimetres", "mm": "millimetres"}

_DOES_NOT_FIT_CHECKS = (
    "check the length unit, the joint columns (their order, their unit, a joint the model couples to "
    "another as a mimic or leaves out), the chain's tip (--tip-link) and the data's rows"
)


@dataclass(frozen=True)
class Extent:
    """The spatial extent of one block of data and of the nominal model at the same joint values.

    Attributes
    ----------
    kind : str
        ``point`` (RMS distance from the centroid) or ``distance`` (RMS bar length).
    data_m, model_m : float
        The extent of the data and of the nominal model, m.
    unit : str
        The length unit the data were read in (``m`` for data given in SI).
    """

    kind: str
    data_m: float
    model_m: float
    unit: str

    @property
    def ratio(self) -> float:
        """Data over model (1 when the units agree; infinite when the model's tool points do not move)."""
        return self.data_m / self.model_m if self.model_m > 0 else math.inf

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (no infinity: the ratio is None when the model's extent is below :data:`MIN_MODEL_EXTENT_M`)."""
        ratio = self.ratio if self.model_m >= MIN_MODEL_EXTENT_M else None
        return {"kind": self.kind, "data_m": self.data_m, "model_m": self.model_m, "ratio": ratio, "unit": self.unit}


@dataclass(frozen=True, kw_only=True)
class Plausibility:
    """What :func:`check_fit` found.

    Attributes
    ----------
    findings : tuple of str
        One sentence per problem; empty when the result is plausible.
    lengths : tuple of dict
        The lengths that moved too far: ``name``, ``nominal`` and ``identified`` (m), ``fraction`` of the reach.
    reach_m : float
        The nominal robot's :func:`reach`, m.
    scale : float
        The calibrated robot's reach over the nominal one's.
    accepted : bool
        Whether the caller accepted an implausible result (``accept_implausible=True``).
    extent : tuple of Extent
        The extents compared before the fit.
    """

    findings: tuple[str, ...] = ()
    lengths: tuple[dict[str, Any], ...] = ()
    reach_m: float = 0.0
    scale: float = 1.0
    accepted: bool = False
    extent: tuple[Extent, ...] = field(default_factory=tuple)

    @property
    def implausible(self) -> bool:
        return bool(self.findings)

    @property
    def message(self) -> str:
        return "; ".join(self.findings)

    def to_dict(self) -> dict[str, Any]:
        """The ``plausibility`` entry of ``result.json`` (SI)."""
        return {
            "implausible": self.implausible,
            "accepted": self.accepted,
            "findings": list(self.findings),
            "lengths": [dict(x) for x in self.lengths],
            "reach_m": self.reach_m,
            "scale": self.scale,
            "extent": [e.to_dict() for e in self.extent],
            "bounds": {
                "extent_ratio": EXTENT_RATIO,
                "length_change_fraction": LENGTH_CHANGE_FRACTION,
                "max_residual_m": MAX_RESIDUAL_M,
                "noise_factor": NOISE_FACTOR,
                "min_misfit_m": MIN_MISFIT_M,
            },
        }


def reach(model: RobotModel, params: NDArray[np.float64] | None = None) -> float:
    """The length of the chain: the distances from the base to each joint frame in turn and to the tool point, m.

    Evaluated at zero joint values; the distance between successive frames does not depend on
    a revolute joint's value. An upper bound of how far the tool gets from the base.
    """
    q = np.zeros((1, model.n_joints))
    origins = [model.base[:3, 3][None, :]]
    if model.joints:
        origins.append(link_frames(model, q, params)[0, :, :3, 3])
    origins.append(forward_kinematics(model, q, params)[:, :3, 3])
    p = np.concatenate(origins)
    return float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))


def likely_unit(factor: float, declared: str) -> str | None:
    """The length unit data read in ``declared`` are probably in, when they came out ``factor`` times too large.

    None when no unit of :data:`~robotcal.core._units.LENGTH_UNITS` other than ``declared`` comes within a
    factor of 3 (the mistake is then not one of units).
    """
    if not (factor > 0 and math.isfinite(factor)):
        return None
    want = LENGTH_UNITS.get(declared, 1.0) / factor  # metres per file unit that would make the factor 1
    best = min(LENGTH_UNITS, key=lambda u: abs(math.log(LENGTH_UNITS[u] / want)))
    return best if best != declared and abs(math.log10(LENGTH_UNITS[best] / want)) < 0.5 else None


def unit_hint(factor: float, declared: str, from_file: bool) -> str:
    """What to do about data ``factor`` times too large read in ``declared``: the likely unit, or what else to check."""
    unit = likely_unit(factor, declared)
    if unit is None:
        return (
            "no length unit explains that factor: check that the model is the robot measured, its chain's tip "
            "(tip_link=) and the data's columns"
        )
    if from_file:
        return (
            f"the data look like {UNIT_NAMES.get(unit, unit)}, not {UNIT_NAMES.get(declared, declared)}; "
            f"declare `# units: length={unit}` or pass length_unit='{unit}'"
        )
    return f"the data look like {UNIT_NAMES.get(unit, unit)}; give them in metres (times {LENGTH_UNITS[unit]:g})"


def _meta(data: Any) -> dict[str, Any]:
    """The data's metadata (the reader's), or none."""
    meta = getattr(data, "meta", None)
    return meta if isinstance(meta, dict) else {}


def _unit_read(data: Any) -> tuple[str, bool]:
    """The length unit the data were read in, and whether a file declared it (the reader's ``units_read``)."""
    read = _meta(data).get("units_read")
    if isinstance(read, dict) and read.get("length") in LENGTH_UNITS:
        return str(read["length"]), True
    return "m", False


def _extent(model: RobotModel, d: Any) -> Extent | None:
    """The extent of one block and the nominal model's (see the module docstring); None for a block without lengths."""
    unit = _unit_read(d)[0]
    m = measurement_model(model, d, checked=False)  # the fit checks the data against the robot
    sizes = m.extent(model)
    return None if sizes is None else Extent(type_kind(m), sizes[0], sizes[1], unit)


def data_extents(model: RobotModel, blocks: Sequence[Any]) -> list[Extent]:
    """The extent of every block that has lengths (see the module docstring), with the nominal model's."""
    return [e for e in (_extent(model, d) for d in blocks) if e is not None]


def check_extent(model: RobotModel, blocks: Sequence[Any], *, refuse: bool = True) -> tuple[list[Extent], list[str]]:
    """Compare the data's extent with the nominal model's; refuse one off by more than :data:`EXTENT_RATIO`.

    Parameters
    ----------
    model : RobotModel
        The nominal robot.
    blocks : sequence of Measurements, DistanceData, PlaneContacts
    refuse : bool
        False: return the problems as warnings instead (``accept_implausible=True``).

    Returns
    -------
    extents : list of Extent
    warnings : list of str
        The problems, when ``refuse`` is False.

    Raises
    ------
    DataError
        Naming the block, both extents, the ratio and the unit the data most likely are in.
    """
    extents, problems = [], []
    for d in blocks:
        e = _extent(model, d)
        if e is not None:
            extents.append(e)
        if e is None or e.model_m < MIN_MODEL_EXTENT_M or 1 / EXTENT_RATIO <= e.ratio <= EXTENT_RATIO:
            continue
        what = {"point": "the measured points span", "distance": "the bar lengths measure"}[e.kind]
        src = _meta(d).get("source")
        problems.append(
            f"{src + ': ' if src else ''}{what} {e.data_m:.3g} m (RMS, read in {e.unit}) where model "
            f"{model.name!r} gives {e.model_m:.3g} m at the same joint values: the data are {e.ratio:.3g} times "
            "the model, beyond the "
            f"factor of {EXTENT_RATIO:g} any calibration allows; {unit_hint(e.ratio, e.unit, _unit_read(d)[1])}"
        )
    if problems and refuse:
        raise DataError(problems[0])
    return extents, problems


def _ignored_columns(d: Any) -> dict[str, str]:
    """The reader's note of each column it did not use though it names a joint (``meta["ignored_columns"]``)."""
    got = _meta(d).get("ignored_columns")
    return got if isinstance(got, dict) else {}


def _declared_noise(blocks: Sequence[Any]) -> float:
    """The smallest positive position noise the data declare (``meta["noise"]["position_sigma_m"]``), m; 0 without."""
    sig = []
    for d in blocks:
        noise = _meta(d).get("noise")
        s = noise.get("position_sigma_m") if isinstance(noise, dict) else None
        if isinstance(s, (int, float)) and math.isfinite(s) and s > 0:
            sig.append(float(s))
    return min(sig, default=0.0)


def _moved_lengths(start: RobotModel, result: IdentificationResult, reach_m: float) -> list[dict[str, Any]]:
    """The robot lengths (unit m, not the device frame) that moved by more than the allowed fraction of the reach."""
    robot = set(start.parameter_names) - set(start.setup_names)
    out = []
    for n, u, a, v in zip(result.names, result.units, result.initial, result.identified):
        frac = abs(float(v) - float(a)) / reach_m if reach_m > 0 else 0.0
        if u == "m" and n in robot and frac > LENGTH_CHANGE_FRACTION:
            out.append({"name": n, "nominal": float(a), "identified": float(v), "fraction": frac})
    return out


def residual_noise(result: IdentificationResult) -> dict[str, float]:
    """The per-axis residual noise of every block with lengths, m: 1.4826 times the median absolute residual.

    Robust: the outliers a fit flags do not raise it. Keys are the block kinds (``point``, ``pose``'s
    position, ``distance``, ``plane``), numbered from the second block of a kind on (``point#2``).
    """
    out: dict[str, float] = {}
    for b in result.blocks:
        cols = {"point": slice(0, 3), "pose": slice(0, 3), "distance": slice(0, 1), "plane": slice(0, 1)}.get(b.kind)
        r = np.asarray(b.residuals, dtype=float)
        if cols is None or r.size == 0:
            continue
        name = b.kind if b.kind not in out else f"{b.kind}#{sum(k.split('#')[0] == b.kind for k in out) + 1}"
        out[name] = float(1.4826 * np.median(np.abs(r[:, cols])))
    return out


def _residual_findings(result: IdentificationResult, declared: float, ignored: str) -> list[str]:
    """The findings "the model does not fit these data": one per block whose residual noise no device explains."""
    out = []
    flagged = int(np.count_nonzero(result.outliers))
    outliers = (
        f"{flagged} row(s) are flagged as outliers, and a few gross ones drag every residual with the linear loss: "
        "drop them or try loss='huber'; "
        if flagged and result.loss == "linear"
        else ""
    )
    for kind, s in residual_noise(result).items():
        relative = max(NOISE_FACTOR * declared, MIN_MISFIT_M)
        if s > MAX_RESIDUAL_M:
            why = f"above the {MAX_RESIDUAL_M * 1e3:g} mm no measuring device's noise reaches"
        elif kind.split("#")[0] in ("point", "pose") and declared > 0 and s > relative:
            why = (
                f"far above the {declared * 1e3:.3g} mm noise the data declare (the bound is {NOISE_FACTOR:g} times "
                f"that, and at least {MIN_MISFIT_M * 1e3:g} mm)"
            )
        else:
            continue
        what = {"point": "point", "pose": "position", "distance": "distance", "plane": "plane contact"}
        out.append(
            f"the model does not fit these data: after calibration the {what[kind.split('#')[0]]} residuals are "
            f"{s * 1e3:.3g} mm per axis (robust: 1.4826 median absolute residual), {why}; "
            f"{ignored}{outliers}{_DOES_NOT_FIT_CHECKS}"
        )
    return out


def check_fit(
    start: RobotModel,
    result: IdentificationResult,
    blocks: Sequence[Any],
    *,
    accepted: bool = False,
    extent: Sequence[Extent] = (),
) -> Plausibility:
    """Whether a fit can be trusted (see the module docstring).

    Parameters
    ----------
    start : RobotModel
        The model the fit started from (its robot lengths are the nominal ones).
    result : IdentificationResult
    blocks : sequence of Measurements, DistanceData, PlaneContacts
        The data (their declared unit, noise and ignored columns name the probable mistake).
    accepted : bool
        Recorded in the :class:`Plausibility` (``accept_implausible=True``).
    extent : sequence of Extent
        The extents :func:`check_extent` compared, recorded.
    """
    reach_m = reach(start)
    calibrated = result.calibrated_model(start)
    scale = reach(calibrated) / reach_m if reach_m > 0 else 1.0
    moved = _moved_lengths(start, result, reach_m)
    findings = []
    if moved:
        unit, from_file = _unit_read(blocks[0]) if blocks else ("m", False)
        # the data's scale against the model's says the unit best; the fitted reach moves only with what was fitted
        factor = next((e.ratio for e in extent if e.model_m >= MIN_MODEL_EXTENT_M), scale)
        names = ", ".join(
            f"{m['name']} {m['nominal']:.4g} m -> {m['identified']:.4g} m ({m['fraction']:.0%} of the reach)"
            for m in moved[:8]
        ) + (f" and {len(moved) - 8} more" if len(moved) > 8 else "")
        findings.append(
            f"implausible calibration: {len(moved)} length(s) of the robot moved by more than "
            f"{LENGTH_CHANGE_FRACTION:.0%} of its {reach_m:.3g} m reach: {names}; the calibrated robot reaches "
            f"{scale:.3g} times as far as the nominal one, and the data span {factor:.3g} times what it reaches: "
            f"{unit_hint(factor, unit, from_file)}"
        )
    ignored = "; ".join(str(w) for b in blocks for w in _ignored_columns(b).values())
    findings += _residual_findings(result, _declared_noise(blocks), ignored + "; " if ignored else "")
    return Plausibility(
        findings=tuple(findings),
        lengths=tuple(moved),
        reach_m=reach_m,
        scale=scale,
        accepted=accepted,
        extent=tuple(extent),
    )

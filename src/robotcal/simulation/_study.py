"""A simulation study: an as-built robot measured in MuJoCo, as ``robotcal simulate`` does it.

:func:`study` is the command's Python equivalent. It draws the as-built robot (random errors in
every geometric parameter, optionally the encoder gains, a marker on the tool), builds the
simulator, measures tool points (at given or random poses, or along a sine trajectory), plane
contacts of a touch probe and ball-bar distances, expresses the points in a measuring device's
frame and adds the noise. The :class:`Study` it returns holds the measurements, the simulated
truth and the set-up, and :meth:`Study.write` writes the measurement file and the truth file
that ``robotcal simulate --out ... --truth ...`` writes, byte for byte for the same inputs,
seeds and ``date``.

Seeds: ``seed`` draws the random poses and the set-up (planes, bar poses), ``error_seed`` the
as-built errors and ``noise_seed`` the noise (both default to ``seed``). The truth and the
set-up are returned for evaluation only; an estimator reads the measurement file.
"""

from __future__ import annotations

import datetime
import json
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robotcal.core import DataError, xyz_rpy_to_matrix
from robotcal.io import ServoSettings, model_to_dict, write_csv, write_native, write_text_atomic
from robotcal.kinematics import Compliance, candidate_poses, compliance_summary
from robotcal.measure import Measurements
from robotcal.model import RobotModel
from robotcal.simulation._as_built import as_built_values
from robotcal.simulation._contacts import (
    bar_poses,
    contact_starts,
    plane_setup,
    simulate_distances,
    touch_planes,
)
from robotcal.simulation._drift import DriftPlan, drifted
from robotcal.simulation._mujoco import DEFAULT_SETTLE_TIME, SettleError, Simulator, SineTrajectory
from robotcal.simulation._truthfile import SETUP_COMMENT

KINDS = ("point", "plane", "distance")
"""What a study measures: tool points, plane contacts (touch probe), ball-bar distances."""


TRAJECTORIES = {"paper": SineTrajectory.paper, "heldout": SineTrajectory.heldout}
"""The named sine trajectories: the paper's q_i = sin t, and the demo's held-out one."""


@dataclass(frozen=True, kw_only=True)
class Study:
    """What :func:`study` simulated.

    Attributes
    ----------
    model : RobotModel
        The robot given (nominal, or its as-built description): what the file names.
    truth : RobotModel
        The simulated robot: ``model`` with the drawn errors and the marker (in the world frame).
    blocks : tuple
        The measurements, in the order of :data:`KINDS`: :class:`Measurements` (tool points, in
        the device frame), :class:`~robotcal.measure.PlaneContacts`,
        :class:`~robotcal.measure.DistanceData`.
    setup : dict
        The set-up's truth: the planes (``planes``, ``touch``), the bar (``bar_length_m``,
        ``pairs``) and the marker folded into the truth's tool point (``marker_m``, m, tool
        frame); empty for points without a marker.
    meta : dict
        The measurement file's metadata: device, what was measured, date, seeds, noise (mm, mrad).
    device : ndarray, shape (4, 4), or None
        The device frame's pose in the world, when one was given.
    """

    model: RobotModel
    truth: RobotModel
    blocks: tuple[Any, ...]
    setup: dict[str, Any] = field(default_factory=dict)
    meta: dict[str, Any] = field(default_factory=dict)
    device: NDArray[np.float64] | None = None

    @property
    def data(self) -> Any:
        """The measurements as the file readers return them: the one block, or the list of blocks."""
        return self.blocks[0] if len(self.blocks) == 1 else list(self.blocks)

    def truth_yaml(self) -> str:
        """The truth file: the simulated robot as YAML, after a comment holding the set-up (if any) as JSON."""
        import yaml

        head = f"{SETUP_COMMENT} {json.dumps(self.setup, allow_nan=False)}\n" if self.setup else ""
        return head + yaml.safe_dump(model_to_dict(self.truth), sort_keys=False)

    def write(
        self, out: str | Path, *, truth: str | Path | None = None, length_unit: str = "m", angle_unit: str = "rad"
    ) -> list[Path]:
        """Write the measurement file (``.csv``, or else native ``.npz``) and, optionally, the truth file.

        Parameters
        ----------
        out : str or Path
            The measurement file; a CSV holds positions only (points with their orientation are
            refused: write a native file).
        truth : str or Path, optional
            The truth file (YAML, see :meth:`truth_yaml`): the robot that ``--model`` reads.
        length_unit, angle_unit : str
            A CSV file's units (the native file is SI).

        Returns
        -------
        list of Path
            The files written.
        """
        if str(out).lower().endswith(".csv"):
            if "orientation" in self.meta.get("measured", ()):
                raise DataError(f"out={str(out)!r}: a CSV file holds positions only; write the orientations to a .npz")
            written = [write_csv(out, self.data, self.model, length_unit=length_unit, angle_unit=angle_unit)]
        else:
            written = [write_native(out, self.data, self.model, **self.meta)]
        if truth is not None:
            written.append(write_text_atomic(truth, self.truth_yaml()))
        return [Path(p) for p in written]


def _now() -> str:
    return datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")


def _figure(value: float) -> float:
    """A value converted for the file's metadata, at 12 significant digits: 0.05 mm stays 0.05, not 0.05000000000000001."""
    return float(f"{value:.12g}")


def as_built_truth(
    model: RobotModel,
    *,
    errors: tuple[float, float] | None = None,
    gain_std: float | None = None,
    marker: ArrayLike | None = None,
    seed: int = 0,
) -> RobotModel:
    """The simulated robot of a study: ``model`` with random as-built errors and a marker.

    Parameters
    ----------
    model : RobotModel
    errors : (float, float), optional
        Standard deviations of the errors of every geometric parameter: lengths, m, and angles,
        rad (:func:`~robotcal.simulation.as_built_values`). None with ``gain_std`` None: no errors.
    gain_std : float, optional
        Standard deviation of the encoder gains' errors (1e-4 is 100 ppm), drawn after the
        geometry, so that a seed gives the same geometry with and without it.
    marker : array_like, shape (3,), optional
        The measured point's offset in the tool frame, m.
    seed : int
        Seed of the draw.
    """
    truth = model
    if errors is not None or gain_std is not None:
        length, angle = (0.0, 0.0) if errors is None else errors
        rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(2)[1])
        truth = model.with_parameters(as_built_values(model, rng, length, angle, gain_std=gain_std))
    if marker is None:
        return truth
    offset = np.asarray(marker, dtype=float)
    if offset.shape != (3,) or not np.all(np.isfinite(offset)):
        raise DataError(f"marker= must be 3 finite numbers (m, in the tool frame), got {marker!r}")
    tool = np.array(truth.tool)
    tool[:3, 3] += tool[:3, :3] @ offset
    return replace(truth, tool=tool)


@dataclass(frozen=True, kw_only=True)
class PointPlan:
    """How a study measures tool points.

    Attributes
    ----------
    poses : ndarray, shape (K, n), optional
        Settle at these joint values (rad or m).
    random : int, optional
        Or settle at this many random non-singular poses (drawn from the study's ``seed``).
    trajectory : {"paper", "heldout"} or SineTrajectory
        Or, with neither, sample this trajectory for ``duration`` s every ``sample_dt`` s.
    duration, sample_dt : float
        s.
    device_frame : tuple of 6 float, optional
        The measuring device's pose in the world: x, y, z (m), roll, pitch, yaw (rad); the
        points are expressed in its frame (in the world's without it).
    orientation : bool
        The device measures the tool's orientation too.
    """

    poses: NDArray[np.float64] | None = None
    random: int | None = None
    trajectory: str | SineTrajectory = "paper"
    duration: float = 10.0
    sample_dt: float = 0.1
    device_frame: tuple[float, ...] | None = None
    orientation: bool = False

    def __post_init__(self) -> None:
        if self.poses is not None and self.random is not None:
            raise DataError("give either poses= or random=, not both")
        if self.random is not None and self.random < 1:
            raise DataError(f"random= must be a positive number of poses, got {self.random}")
        if isinstance(self.trajectory, str) and self.trajectory not in TRAJECTORIES:
            raise DataError(f"trajectory= must be one of {', '.join(TRAJECTORIES)} or a SineTrajectory")
        if self.device_frame is not None:
            v = np.asarray(self.device_frame, dtype=float)
            if v.shape != (6,) or not np.all(np.isfinite(v)):
                raise DataError(f"device_frame= must be 6 finite numbers (m, rad), got {self.device_frame!r}")

    @property
    def device(self) -> NDArray[np.float64] | None:
        """The device frame's pose in the world, shape (4, 4), or None."""
        if self.device_frame is None:
            return None
        v = np.asarray(self.device_frame, dtype=float)
        return xyz_rpy_to_matrix(v[:3], v[3:])


@dataclass(frozen=True, kw_only=True)
class SetPlan:
    """The set-up of a study's plane contacts and ball-bar distances.

    Attributes
    ----------
    planes, contacts : int
        Planes of the set-up, and touch-probe contacts on each (at least 3).
    pairs : int
        Ball-bar pairs of poses.
    bar_length : float
        The bar's length, m: each pair's nominal tool points are this far apart.
    """

    planes: int = 3
    contacts: int = 8
    pairs: int = 20
    bar_length: float = 0.3

    def __post_init__(self) -> None:
        for name in ("planes", "pairs"):
            if getattr(self, name) < 1:
                raise DataError(f"{name}= must be a positive count, got {getattr(self, name)}")
        if self.contacts < 3:
            raise DataError(f"contacts= must be at least 3 (contacts per plane), got {self.contacts}")
        if not (np.isfinite(self.bar_length) and self.bar_length > 0):
            raise DataError(f"bar_length= must be a finite positive length (m), got {self.bar_length!r}")


@dataclass(frozen=True, kw_only=True)
class Noise:
    """A study's measurement noise: standard deviations, SI.

    Attributes
    ----------
    position : float
        Per position axis, m; of each distance, or of each contact along its plane's normal.
    joint : float
        Of the recorded joint values, rad (or m).
    orientation : float
        Per orientation axis, rad (points measured with their orientation only).
    """

    position: float = 0.0
    joint: float = 0.0
    orientation: float = 0.0

    def __post_init__(self) -> None:
        for name in ("position", "joint", "orientation"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise DataError(f"{name}= must be a finite non-negative noise level, got {v!r}")


def _in_device_frame(data: Measurements, plan: PointPlan) -> Measurements:
    """The points as the device sees them: in its frame, with the orientation only if it measures it."""
    D = plan.device
    if D is not None:
        Dinv = np.linalg.inv(D)
        data = replace(
            data,
            position=data.position @ Dinv[:3, :3].T + Dinv[:3, 3],
            orientation=None if data.orientation is None else Dinv[:3, :3] @ data.orientation,
        )
    return data if plan.orientation else replace(data, orientation=None)


def _noisy(data: Measurements, noise: Noise, seed: int) -> Measurements:
    if not (noise.position or noise.joint or noise.orientation):
        return data
    seq = np.random.SeedSequence(seed).spawn(2)[0]
    return data.with_noise(noise.position, noise.joint, orientation_sigma=noise.orientation, seed=seq)


def _points(model: RobotModel, sim: Simulator, plan: PointPlan, seed: int) -> Measurements:
    """The tool points: settled at the plan's poses or random poses, else sampled along its trajectory."""
    if plan.poses is not None:
        return sim.settle(plan.poses)
    if plan.random is not None:
        return sim.settle(candidate_poses(model, plan.random, seed=seed))
    trajectory = plan.trajectory
    if isinstance(trajectory, str):
        trajectory = TRAJECTORIES[trajectory](model.n_joints)
    return sim.run(trajectory, plan.duration, plan.sample_dt)


def _grown(
    data: Measurements, truth: RobotModel, drift: DriftPlan | None, kinds: list[str]
) -> tuple[Measurements, RobotModel]:
    """The points and the truth with the plan's drift (:func:`~robotcal.simulation.drifted`; none: as they are)."""
    if drift is None:
        return data, truth
    if kinds != ["point"]:
        other = ", ".join(k for k in kinds if k != "point")
        raise DataError(f"drift= grows the arm for the tool points only, not for the {other} that kinds= lists")
    return drifted(data, truth, drift)


def _sets(
    model: RobotModel, sim: Simulator, kinds: Sequence[str], plan: SetPlan, noise: Noise, noise_seed: int, seed: int
) -> tuple[list[Any], dict[str, Any]]:
    """The plane contacts and ball-bar distances, and their set-up (truth)."""
    blocks: list[Any] = []
    setup: dict[str, Any] = {}
    seeds = np.random.SeedSequence(noise_seed).spawn(4)
    kind = "plane"
    try:
        if "plane" in kinds:
            cand = candidate_poses(model, max(200, 10 * plan.planes * plan.contacts), seed=seed + 1)
            planes = plane_setup(model, cand, plan.planes, seed=seed)
            starts, which = contact_starts(model, cand, planes, plan.contacts)
            touched, info = touch_planes(
                sim, model, planes, starts, which, noise=noise.position, joint_noise=noise.joint, seed=seeds[2]
            )
            blocks.append(touched)
            setup.update(planes=[p.to_dict() for p in planes], touch=info)
        kind = "distance"
        if "distance" in kinds:
            cand = candidate_poses(model, max(100, 6 * plan.pairs), seed=seed + 2)
            q, pairs = bar_poses(model, cand, plan.pairs, plan.bar_length)
            blocks.append(
                simulate_distances(sim, q, pairs, noise=noise.position, joint_noise=noise.joint, seed=seeds[3])
            )
            setup.update(bar_length_m=plan.bar_length, pairs=plan.pairs)
    except SettleError as e:  # a pose the study chose: say which measurement it was for
        e.kind = kind
        raise
    return blocks, setup


def _kinds(kinds: Sequence[str], points: PointPlan, noise: Noise) -> list[str]:
    chosen = list(kinds)
    bad = [k for k in chosen if k not in KINDS]
    if bad or not chosen or len(set(chosen)) != len(chosen):
        raise DataError(f"kinds= must list some of {', '.join(KINDS)} once each, got {chosen!r}")
    pointed = points.poses is not None or points.random is not None or points.device_frame is not None
    if "point" not in chosen and (pointed or points.orientation):
        raise DataError("points= is the plan of kinds= 'point', which kinds= does not list")
    if noise.orientation and not points.orientation:
        raise DataError(
            "the orientation noise needs points measured with their orientation (PointPlan(orientation=True))"
        )
    return [k for k in KINDS if k in chosen]


def _meta(kinds: list[str], points: PointPlan, noise: Noise, seeds: dict[str, Any]) -> dict[str, Any]:
    """The measurement file's metadata (noise in mm and mrad, the device frame's angles in degrees)."""
    device = "mujoco"
    if points.device_frame is not None:
        v = np.asarray(points.device_frame, dtype=float)
        device += f" seen from device frame {[_figure(x) for x in np.r_[v[:3], np.degrees(v[3:])]]}"
    measured = (["position", "orientation"] if points.orientation else ["position"]) if "point" in kinds else []
    return {
        "device": device,
        "measured": measured + [{"plane": "plane contacts", "distance": "distances"}[k] for k in kinds if k != "point"],
        **seeds,
        "noise_mm": _figure(noise.position * 1e3),
        "noise_mrad": _figure(noise.orientation * 1e3),
        "joint_noise_mrad": _figure(noise.joint * 1e3),
    }


def _elastic(truth: RobotModel, compliance: Compliance | None) -> RobotModel:
    """The as-built ``truth`` with the compliance family ``compliance`` in place of its own (an elastic arm)."""
    if compliance is None:
        return truth
    return replace(truth, families=tuple(f for f in truth.families if f.kind != compliance.kind)).with_family(
        compliance
    )


def _payload(truth: RobotModel) -> dict[str, Any]:
    """The metadata of the payload an elastic arm carries (the user knows it: not truth), else nothing."""
    load = (compliance_summary(truth) or {}).get("payload")
    return {} if load is None else {"payload": load}


def study(
    model: RobotModel,
    *,
    kinds: Sequence[str] = ("point",),
    points: PointPlan = PointPlan(),
    sets: SetPlan = SetPlan(),
    noise: Noise = Noise(),
    errors: tuple[float, float] | None = None,
    gain_std: float | None = None,
    marker: ArrayLike | None = None,
    servo: ServoSettings = ServoSettings(),
    settle_time: float = DEFAULT_SETTLE_TIME,
    seed: int = 0,
    error_seed: int | None = None,
    noise_seed: int | None = None,
    date: str | None = None,
    drift: DriftPlan | None = None,
    compliance: Compliance | None = None,
) -> Study:
    """Simulate measurements of an as-built ``model`` in MuJoCo: ``robotcal simulate`` in Python.

    Parameters
    ----------
    model : RobotModel
        The robot the as-built one is drawn from (nominal, or an as-built description).
    kinds : sequence of {"point", "plane", "distance"}
        Tool points (measured as ``points`` says), touch-probe plane contacts and ball-bar
        distances (set up as ``sets`` says).
    noise : Noise
    errors, gain_std, marker
        The as-built draw, :func:`as_built_truth`.
    servo, settle_time
        The simulated servos and the longest wait for a pose to settle, s.
    seed, error_seed, noise_seed : int
        Seeds of the poses and set-up, of the as-built errors and of the noise (default ``seed``).
    date : str, optional
        The file's date (ISO 8601), default now: given, the same inputs give the same bytes.
    drift, compliance : DriftPlan, Compliance, optional
        Lengths that grow with a per-pose covariate (:func:`drifted`); an elastic arm's family
        (:func:`_elastic`: its payload goes in the metadata, its c_i in the truth).

    Raises
    ------
    SettleError
        A pose did not settle; its ``kind`` says what for (``pose`` indexes the points' poses).
    """
    chosen = _kinds(kinds, points, noise)
    error_seed, noise_seed = (seed if s is None else s for s in (error_seed, noise_seed))
    drawn = as_built_truth(model, errors=errors, gain_std=gain_std, marker=marker, seed=error_seed)
    truth = _elastic(drawn, compliance)
    sim = Simulator(truth, servo=servo, settle_time=settle_time)
    blocks: list[Any] = []
    if "point" in chosen:
        measured_points, truth = _grown(_points(model, sim, points, seed), truth, drift, chosen)
        blocks.append(_noisy(_in_device_frame(measured_points, points), noise, noise_seed))
    measured, setup = _sets(model, sim, chosen, sets, noise, noise_seed, seed)
    setup |= {} if marker is None else {"marker_m": [float(v) for v in np.asarray(marker, dtype=float)]}  # truth_marker
    seeds = {"date": date or _now(), "seed": seed, "error_seed": error_seed, "noise_seed": noise_seed}
    meta = _meta(chosen, points, noise, seeds) | _payload(truth)
    return Study(model=model, truth=truth, blocks=(*blocks, *measured), setup=setup, meta=meta, device=points.device)

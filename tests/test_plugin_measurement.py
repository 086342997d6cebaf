"""A measurement type from outside the package: a laser tracker's direction-only observation.

Nothing under ``src/`` names it. The tracker at a station sees the unit vector from the station to
the tool point (it lost the distance: an interferometer beam break, or a camera-like angle-only
head), in the robot's base frame. The station positions are the type's nuisance parameters,
started in closed form by triangulating the directions on the nominal robot's tool points (why
not a known station: then the directions would fix the base frame and the scale by a
hand-measured station, which hides what the plug-in must bring: its own nuisance parameters).
Directions fix no scale (an arm and its stations scaled about the base see the same directions),
so the model says ``fixes_scale = False`` and the package holds a length as it does for plane
contacts. It has no points, so nothing is registered on it: calibrate fits the tool point only as
its *before* model (the stated skip of registration).

The data come from an as-built robot's own kinematics; the estimator gets the nominal one.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest

from conftest import calibration_space, perturbed_vector, random_model
from robotcal import forward_kinematics
from robotcal.core import DataError
from robotcal.identification import (
    MeasurementBase,
    MeasurementType,
    identify,
    measurement_model,
    measurement_types,
    register_measurement,
    scale_length,
    unregister_measurement,
)
from robotcal.kinematics import compile_chain, parameter_jacobian
from robotcal.params import Block
from robotcal.report import write_report
from robotcal.workflow import calibrate, read_bundle, validate, write_bundle

STATIONS = np.array([[1.2, -0.8, 0.3], [-0.9, 1.1, 0.6]])
SIGMA = 1e-6  # rad, per axis of the unit vector


@dataclass(frozen=True, eq=False)
class Directions:
    """Unit vectors (N, 3) from station ``station[i]`` (an index into ``names``) to the tool point at ``q[i]``."""

    q: np.ndarray
    direction: np.ndarray
    station: np.ndarray
    names: tuple[str, ...]
    meta: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.q)


def _projectors(u: np.ndarray) -> np.ndarray:
    return np.eye(3) - u[:, :, None] * u[:, None, :]


@dataclass(frozen=True, eq=False)
class DirectionModel(MeasurementBase):
    """Residual (N, 3): measured minus modelled unit vector; nuisance: each station's position (m)."""

    data: Directions
    nuisance: tuple[Block, ...] = ()
    kind: str = "direction"

    dim = 3
    quantities = {"direction": slice(0, 3)}  # noqa: RUF012
    units = {"direction": "1"}  # noqa: RUF012
    fixes_scale = False

    @property
    def q(self) -> np.ndarray:
        return self.data.q

    def __len__(self) -> int:
        return len(self.data)

    def size(self, model: Any, whitener: np.ndarray | None = None) -> float:
        return 1.0 if whitener is None else float(abs(whitener[0, 0]))  # unit vectors

    def subset(self, rows: Any) -> DirectionModel:
        d, r = self.data, np.asarray(rows, dtype=int)
        return DirectionModel(Directions(d.q[r], d.direction[r], d.station[r], d.names, d.meta), self.nuisance)

    def _geometry(self, p: np.ndarray, nuisance: Any) -> tuple[np.ndarray, np.ndarray]:
        v = p - np.asarray(nuisance, dtype=float).reshape(-1, 3)[self.data.station]
        r = np.linalg.norm(v, axis=1)
        return v / r[:, None], r

    def residual(self, model: Any, params: Any, nuisance: Any = ()) -> np.ndarray:
        u, _ = self._geometry(forward_kinematics(model, self.data.q, params)[:, :3, 3], nuisance)
        return self.data.direction - u

    def jacobian(self, model: Any, params: Any, nuisance: Any = ()) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        T, J = parameter_jacobian(model, self.data.q, params)
        u, r = self._geometry(T[:, :3, 3], nuisance)
        P = _projectors(u) / r[:, None, None]  # d u / d p
        Jn = np.zeros((len(u), 3, 3 * len(self.data.names)))
        for k in range(len(self.data.names)):
            rows = self.data.station == k
            Jn[rows, :, 3 * k : 3 * k + 3] = -P[rows]
        return self.data.direction - u, P @ J[:, :3], Jn

    def check(self, model: Any) -> np.ndarray:
        """Residuals with each station triangulated on ``model``'s tool points (a validation fits them)."""
        p = forward_kinematics(model, self.data.q)[:, :3, 3]
        return self.residual(model, None, _triangulate(self.data, p))


def _triangulate(data: Directions, p: np.ndarray) -> np.ndarray:
    """Each station's least-squares position (3K,): the point nearest to every line ``p_i + t u_i``."""
    P = _projectors(data.direction)
    out = []
    for k in range(len(data.names)):
        rows = data.station == k
        out.append(np.linalg.solve(P[rows].sum(axis=0), np.einsum("nij,nj->i", P[rows], p[rows])))
    return np.concatenate(out)


def direction_model(robot: Any, data: Directions, params: Any = None, **_: Any) -> DirectionModel:
    start = _triangulate(data, forward_kinematics(robot, data.q, params)[:, :3, 3]).reshape(-1, 3)
    blocks = tuple(
        Block(
            name=f"station_{n}",
            names=tuple(f"station_{n}_{c}" for c in "xyz"),
            units=("m",) * 3,
            scales=[1e-3] * 3,
            nominal=start[k],
            always=True,
        )
        for k, n in enumerate(data.names)
    )
    return DirectionModel(data, blocks)


DIRECTION = MeasurementType(
    kind="direction",
    data_type=Directions,
    build=direction_model,
    label="tracker direction",
    row="directions",
    error="direction error [mrad]",
    nuisance=("station_",),
    scale_note="a larger arm seen from farther stations looks the same",
)


@pytest.fixture(scope="module", autouse=True)
def registered():
    register_measurement(DIRECTION)
    yield DIRECTION
    unregister_measurement("direction")


@pytest.fixture(scope="module")
def arm():
    return random_model(np.random.default_rng(7), 6, "mdh")


def _poses(model, count, seed):
    lim = model.sampling_limits
    return np.random.default_rng(seed).uniform(lim[:, 0], lim[:, 1], (count, model.n_joints))


def _observe(truth, q, sigma=0.0, seed=0):
    """What the tracker sees of ``truth`` at ``q`` from both stations (each pose from each), with seeded noise."""
    p = np.repeat(forward_kinematics(truth, q)[:, :3, 3], 2, axis=0)
    station = np.tile([0, 1], len(q))
    v = p - STATIONS[station]
    u = v / np.linalg.norm(v, axis=1)[:, None]
    u = u + np.random.default_rng(seed).normal(0, sigma, u.shape)
    return Directions(np.repeat(q, 2, axis=0), u / np.linalg.norm(u, axis=1)[:, None], station, ("A", "B"))


@pytest.fixture(scope="module")
def case(arm):
    """The parameters to fit (the base set of ``dh,tool`` less the scale's length), and an as-built truth."""
    q = _poses(arm, 40, 1)
    nominal = direction_model(arm, _observe(arm, q))
    held = scale_length(arm, [nominal], "dh,tool")
    assert held is not None
    spec = f"dh,tool,-{held}"
    base = [n for n in identify(arm, nominal, spec).names if n in arm.parameter_names]
    phi = perturbed_vector(arm, np.random.default_rng(2), 2e-3, 2e-3, base)
    return spec, base, arm.with_parameters(phi), phi, q


# ----------------------------------------------------------------------------- the model itself


def test_direction_jacobian_against_finite_differences(arm):
    space = calibration_space(arm)
    chain = compile_chain(arm, space)
    phi = perturbed_vector(arm, np.random.default_rng(3), 1e-3, 1e-3)
    m = direction_model(arm, _observe(arm, _poses(arm, 10, 4)))
    nuisance = np.concatenate([b.nominal for b in m.nuisance]) + 0.01
    _, J, Jn = m.jacobian(chain, phi, nuisance)
    assert J.shape == (20, 3, len(phi)) and Jn.shape == (20, 3, 6)
    h = 1e-6
    for c in range(len(phi)):
        e = np.zeros_like(phi)
        e[c] = h
        fd = -(m.residual(chain, phi + e, nuisance) - m.residual(chain, phi - e, nuisance)) / (2 * h)
        np.testing.assert_allclose(J[:, :, c], fd, atol=1e-7, err_msg=space.names[c])
    for c in range(6):
        e = np.zeros(6)
        e[c] = h
        fd = -(m.residual(chain, phi, nuisance + e) - m.residual(chain, phi, nuisance - e)) / (2 * h)
        np.testing.assert_allclose(Jn[:, :, c], fd, atol=1e-7)


@pytest.mark.slow
def test_identify_recovers_the_truth_and_the_stations(arm, case):
    spec, base, truth, phi, q = case
    res = identify(arm, _observe(truth, q), spec, check_jacobian=True)
    assert res.converged and res.rms_residual < 1e-12
    assert res.jacobian_check["kind"] == "direction" and res.jacobian_check["relative_error"] < 1e-6
    assert [n for n in res.names if n in arm.parameter_names] == base
    for n in base:
        i = arm.parameter_index(n)
        assert abs(res.parameters[i] - phi[i]) < 1e-9, n
    got = np.array([[res.nuisance[f"station_{s}_{c}"] for c in "xyz"] for s in "AB"])
    np.testing.assert_allclose(got, STATIONS, atol=1e-9)
    assert res.blocks[0].kind == "direction" and res.blocks[0].extra["station_A_x"] == res.nuisance["station_A_x"]
    assert any("tracker directions alone fix no scale (a larger arm seen from farther" in w for w in res.warnings)


def test_check_jacobian_names_the_worst_column_of_a_wrong_plugin(arm):
    class Forgetful(DirectionModel):  # forgets the stations' part of the Jacobian
        def jacobian(self, model, params, nuisance=()):
            r, J, Jn = super().jacobian(model, params, nuisance)
            return r, J, np.zeros_like(Jn)

    m = direction_model(arm, _observe(arm, _poses(arm, 20, 5)))
    wrong = Forgetful(m.data, m.nuisance)
    with pytest.raises(DataError, match=r"'direction' \(data block 0\).*column station_A_x is off by 1 relative"):
        identify(arm, wrong, "dh", check_jacobian=True)
    res = identify(arm, m, "dh", check_jacobian=True)  # the right one passes
    assert res.jacobian_check["relative_error"] < 1e-6


def test_registration_clashes_name_both(registered):
    with pytest.raises(DataError, match=r"'again': data type Directions is registered already, by .*'direction'"):
        register_measurement(MeasurementType(**{**registered.__dict__, "kind": "again", "nuisance": ()}))
    clash = {**registered.__dict__, "data_type": type("Other", (), {})}
    with pytest.raises(DataError, match=r"kind 'plane' is taken by 'plane'"):
        register_measurement(MeasurementType(**{**clash, "kind": "plane", "nuisance": ()}))
    with pytest.raises(DataError, match=r"nuisance name 'plane_x_' clashes with 'plane_' of measurement type 'plane'"):
        register_measurement(MeasurementType(**{**clash, "kind": "other", "nuisance": ("plane_x_",)}))
    with pytest.raises(DataError, match=r"'bar_length' clashes with 'bar_length' of measurement type 'distance'"):
        register_measurement(MeasurementType(**{**clash, "kind": "other", "nuisance": ("bar_length",)}))
    with pytest.raises(DataError, match=r"nuisance name 'base_x' clashes with the robot's or the set-up's"):
        register_measurement(MeasurementType(**{**clash, "kind": "other", "nuisance": ("base_x",)}))
    with pytest.raises(DataError, match=r"measurement type 'Bad kind': kind must be a lower-case name"):
        register_measurement(MeasurementType(**{**clash, "kind": "Bad kind", "nuisance": ()}))
    with pytest.raises(DataError, match=r"'other': data_type must be a class and build a callable"):
        register_measurement(MeasurementType(**{**clash, "kind": "other", "build": None, "nuisance": ()}))
    with pytest.raises(DataError, match=r"'station_' of measurement type 'direction'"):
        register_measurement(MeasurementType(**{**clash, "kind": "other", "nuisance": ("station_C_x",)}))
    assert [t.kind for t in measurement_types()] == ["point", "distance", "plane", "torque", "direction"]  # none added


def test_identify_refuses_data_of_no_registered_type(arm):
    with pytest.raises(
        DataError,
        match=r"data= must be Measurements, DistanceData, PlaneContacts.* or Directions or a list of them, got object",
    ):
        measurement_model(arm, object())


# ----------------------------------------------------------------------------- through the workflow


@pytest.mark.slow
def test_calibrate_validate_bundle_and_report(arm, case, tmp_path):
    spec, _, truth, _, q = case
    data = _observe(truth, q, SIGMA, seed=6)
    c = calibrate(arm, data, spec, holdout=0.25, seed=0)
    assert not c.registered and c.registration.rms == 0.0  # no points: nothing registered (the stated skip)
    assert {n.split("_")[0] for n in c.before.names} == {"tool", "station"}  # before: the tool point and stations
    hold = c.holdout.comparison
    assert c.holdout.method == "holdout" and hold.kind == "direction" and hold.poses == 20  # 25 % of 80
    assert sorted([*c.poses.held_out, *c.poses.used]) == list(range(80))
    # unit-vector errors: after calibration at the noise (|e| of 3 axes, 2 of them free), before far above
    assert hold.after.rms * 1e-3 < 3 * SIGMA and hold.before.rms > 30 * hold.after.rms
    lo, hi = hold.after.rms_ci95
    assert lo <= hold.after.rms <= hi and hold.verdict == "better"
    # the calibrated arm predicts the truth's tool points (up to the scale's length, held at nominal = truth's)
    qn = _poses(arm, 50, 7)
    err = forward_kinematics(c.calibrated, qn)[:, :3, 3] - forward_kinematics(truth, qn)[:, :3, 3]
    assert np.sqrt(np.mean(np.sum(err**2, axis=1))) < 2e-5
    summary = write_bundle(c, tmp_path / "result", data)
    assert summary["holdout"]["kind"] == "direction"
    bundle = read_bundle(tmp_path / "result")
    v = validate(bundle, _observe(truth, _poses(arm, 30, 8), SIGMA, seed=9))
    (b,) = v["blocks"]
    assert b["kind"] == "direction" and b["poses"] == 60 and b["verdict"] == "better"
    assert b["after_mm"]["rms"] * 1e-3 < 3 * SIGMA
    page = write_report(tmp_path / "result").read_text()
    assert "Direction error (20 directions)" in page and "direction error [mrad]" in page
    assert "Accuracy on held-out directions (holdout, 20 directions)" in page


def test_nothing_in_the_package_names_the_plugin():
    from pathlib import Path

    import robotcal

    root = Path(robotcal.__file__).parent
    text = "\n".join(p.read_text(encoding="utf-8") for p in root.rglob("*.py"))
    for name in ("DirectionModel", "Directions(", "Directions:", "direction_model", "station_", "tracker direction"):
        assert name not in text, name

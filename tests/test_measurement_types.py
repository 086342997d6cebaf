"""Ball-bar distances, plane contacts and mixed data sets: the measurement models and their fits.

The data come from an as-built RobotModel's own kinematics (its forward_kinematics is the truth);
the estimator gets only the nominal model and the data. Plane contacts are made by choosing
random poses and moving the as-built tool onto the plane with Newton steps on the one joint that
moves it most along the plane's normal.
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import calibration_space, perturbed_vector, random_model
from robotcal import Measurements, forward_kinematics, load_builtin
from robotcal.core import DataError, ParameterError
from robotcal.identification import (
    DistanceModel,
    PlaneModel,
    PointModel,
    PoseModel,
    identify,
    measurement_model,
)
from robotcal.kinematics import compile_chain, joint_jacobian
from robotcal.measure import DistanceData, PlaneContacts
from robotcal.params import Block, ParameterSpace, select_parameters
from robotcal.validation import heldout_residuals

NORMALS = np.array([[1.0, 0.2, 0.1], [-0.1, 1.0, 0.3], [0.2, -0.1, 1.0]])
NORMALS = NORMALS / np.linalg.norm(NORMALS, axis=1)[:, None]


@pytest.fixture(scope="module")
def arm():
    return random_model(np.random.default_rng(7), 6, "mdh")


def _poses(model, count, seed):
    lim = model.sampling_limits
    return np.random.default_rng(seed).uniform(lim[:, 0], lim[:, 1], (count, model.n_joints))


def _pairs(count, n_pairs, seed):
    rng = np.random.default_rng(seed)
    i = rng.integers(0, count, n_pairs)
    j = (i + rng.integers(1, count, n_pairs)) % count
    return np.stack([i, j], axis=1)


def _distances(truth, q, pairs, sigma=0.0, seed=0):
    p = forward_kinematics(truth, q)[:, :3, 3]
    L = np.linalg.norm(p[pairs[:, 0]] - p[pairs[:, 1]], axis=1)
    return DistanceData(q, pairs, L + np.random.default_rng(seed).normal(0, sigma, len(L)))


def _contacts(truth, count, seed, offsets=None):
    """``count`` contacts of ``truth``'s tool point with each of the three planes (NORMALS, offsets
    through its workspace): random poses, then Newton steps on the joint that moves the point most
    along the plane's normal; poses where Newton does not close the gap are left out."""
    q = _poses(truth, 6 * count, seed) * 0.7
    plane = np.repeat(np.arange(3), 2 * count)
    p0 = forward_kinematics(truth, q)[:, :3, 3]
    d = np.array([np.median(p0[plane == k] @ NORMALS[k]) for k in range(3)]) if offsets is None else offsets
    rows = np.arange(len(q))
    for _ in range(30):
        T, J = joint_jacobian(truth, q)
        f = np.sum(NORMALS[plane] * T[:, :3, 3], axis=1) - d[plane]
        g = np.einsum("ni,nij->nj", NORMALS[plane], J[:, :3])
        j = np.argmax(np.abs(g), axis=1)
        q[rows, j] -= np.clip(f / g[rows, j], -0.3, 0.3)
    gap = np.sum(NORMALS[plane] * forward_kinematics(truth, q)[:, :3, 3], axis=1) - d[plane]
    keep = np.concatenate([np.flatnonzero((plane == k) & (np.abs(gap) < 1e-14))[:count] for k in range(3)])
    assert len(keep) == 3 * count
    return PlaneContacts(q[keep], plane[keep], ("floor", "wall", "ramp")), d


def _truth(model, names, seed):
    """The as-built robot and its parameter vector in ``model``'s parameterisation."""
    phi = perturbed_vector(model, np.random.default_rng(seed), 2e-3, 2e-3, names)
    return model.with_parameters(phi), phi


def _base_set(model, data, spec):
    """The robot parameters of ``spec`` the data's design can determine (fit of the nominal's own data)."""
    res = identify(model, data, spec)
    return [n for n in res.names if n in model.parameter_names]


# ----------------------------------------------------------------------------- parameter space


def test_parameter_space_blocks_and_selection(arm):
    space = ParameterSpace.from_model(arm).with_blocks(
        Block(name="bar_length", names=("bar_length",), units=("m",), scales=[1e-3], nominal=[0.3]),
        Block(
            name="plane_t",
            names=("plane_t_u", "plane_t_v", "plane_t_d"),
            units=("rad", "rad", "m"),
            scales=[1e-3] * 3,
            nominal=[0, 0, 0.5],
        ),
    )
    P = len(arm.parameter_names)
    F = P + 6  # the set-up's device frame base_* comes right after the robot
    assert space.names[:P] == arm.parameter_names and len(space) == F + 4
    assert space.names[P:F] == arm.setup_names and "base_x" not in arm.parameter_names
    assert [b.name for b in space.blocks] == ["robot", "frame", "bar_length", "plane_t"]
    assert space.index("plane_t_d") == F + 3 and space.slice("plane_t") == slice(F + 1, F + 4)
    assert space.units[F:] == ("m", "rad", "rad", "m") and space.nominal[F] == 0.3
    np.testing.assert_array_equal(space.scales[:P], arm.parameter_scales)
    assert select_parameters(space, "plane_*") == [F + 1, F + 2, F + 3]
    assert select_parameters(space, "d*,bar_length") == select_parameters(arm, "d*") + [F]
    assert select_parameters(space, "base") == list(range(P, F)) == select_parameters(arm, "base")
    # the device frame is a nuisance block of the set-up, like the bar and the planes
    assert select_parameters(space, "all,-nuisance,-tool_r*") == select_parameters(arm, "all,-base,-tool_r*")
    with pytest.raises(ParameterError, match="plane_x"):
        select_parameters(space, "plane_x*")
    with pytest.raises(ParameterError, match="bar_length"):
        space.with_blocks(Block(name="again", names=("bar_length",), units=("m",), scales=[1e-3], nominal=[0.0]))


# ----------------------------------------------------------------------------- Jacobians


def _check_jacobian(model, mm, nuisance, tol=1e-6, at_nominal=False):
    space = calibration_space(model)  # the chain applies the device frame (and markers) of the set-up
    chain = compile_chain(model, space)
    phi = space.nominal if at_nominal else perturbed_vector(model, np.random.default_rng(3), 1e-3, 1e-3)
    _, J, Jn = mm.jacobian(chain, phi, nuisance)
    h = 1e-6
    for c in range(len(phi)):
        e = np.zeros_like(phi)
        e[c] = h
        fd = -(mm.residual(chain, phi + e, nuisance) - mm.residual(chain, phi - e, nuisance)) / (2 * h)
        np.testing.assert_allclose(J[:, :, c], fd, atol=tol, err_msg=space.names[c])
    for c in range(len(nuisance)):
        e = np.zeros(len(nuisance))
        e[c] = h
        fd = -(mm.residual(chain, phi, nuisance + e) - mm.residual(chain, phi, nuisance - e)) / (2 * h)
        np.testing.assert_allclose(Jn[:, :, c], fd, atol=tol)
    assert J.shape == (len(mm), mm.dim, len(phi)) and Jn.shape == (len(mm), mm.dim, len(nuisance))


def test_jacobians_against_finite_differences(arm):
    q = _poses(arm, 12, 1)
    T = forward_kinematics(arm, q)
    points = Measurements(q, T[:, :3, 3] + 1e-3, orientation=T[:, :3, :3])
    _check_jacobian(arm, PointModel(points), np.zeros(0))
    # orientation rows linearise the rotation vector with the angular rate: exact at zero residual
    at_truth = Measurements(q, T[:, :3, 3], orientation=T[:, :3, :3])
    _check_jacobian(arm, PoseModel(at_truth, (True, False, True, True, False, True)), np.zeros(0), at_nominal=True)
    dist = measurement_model(arm, DistanceData(q, _pairs(12, 20, 2), np.full(20, 0.1), length_known=False))
    assert isinstance(dist, DistanceModel) and dist.nuisance[0].names == ("bar_length",)
    _check_jacobian(arm, dist, np.array([0.05]))
    contacts, _ = _contacts(arm, 5, 4)
    planes = measurement_model(arm, contacts)
    assert isinstance(planes, PlaneModel)
    _check_jacobian(arm, planes, np.concatenate([b.nominal for b in planes.nuisance]) + 0.01)


# ----------------------------------------------------------------------------- distances


def test_distance_only_recovers_identifiable_parameters(arm):
    q = _poses(arm, 40, 11)
    pairs = _pairs(40, 240, 12)
    base = _base_set(arm, _distances(arm, q, pairs), "all")
    assert not any(n.startswith("base_") for n in base)
    truth, phi = _truth(arm, base, 13)
    res = identify(arm, _distances(truth, q, pairs), "all")
    assert res.converged and res.rms_residual < 1e-12
    # the base frame (6 dof) is not observable from distances, and the result says so
    frame = [f"base_{f}" for f in ("x", "y", "z", "rx", "ry", "rz")]
    assert set(frame) <= set(res.unidentifiable)
    assert any(all(n in w for n in frame) and "cannot be identified" in w for w in res.warnings)
    for n in base:
        i = arm.parameter_index(n)
        assert abs(res.parameters[i] - phi[i]) < 1e-9, n
    # and the calibrated model's distances between new poses are the truth's
    q_new = _poses(arm, 30, 14)
    pairs_new = _pairs(30, 60, 15)
    np.testing.assert_allclose(heldout_residuals(arm, res, _distances(truth, q_new, pairs_new)), 0.0, atol=1e-9)
    assert res.blocks[0].kind == "distance" and res.blocks[0].count == 240


def test_encoder_gains_plug_into_distance_data(arm):
    """The gains family and the distance model meet only in identify: 0.1 % gains from a ball bar."""
    q = _poses(arm, 40, 21)
    pairs = _pairs(40, 240, 22)
    base = _base_set(arm, _distances(arm, q, pairs), "dh,gains")
    gains = [n for n in base if n.startswith("gain")]
    assert len(gains) == len(arm.gain_names)  # a bar sees every encoder's scale
    truth, phi = _truth(arm, [n for n in base if not n.startswith("gain")], 23)
    truth = truth.with_parameters({g: 1e-3 * (1 + k) for k, g in enumerate(arm.gain_names)})
    res = identify(arm, _distances(truth, q, pairs), "dh,gains")
    assert res.converged and res.rms_residual < 1e-12
    for k, g in enumerate(arm.gain_names):
        true = 1e-3 * (1 + k)
        assert abs(res.parameters[arm.parameter_index(g)] - true) < 1e-6 * true, g  # 1e-6 relative


def test_distance_noise_reaches_the_floor_on_heldout_pairs(arm):
    sigma = 1e-5
    q = _poses(arm, 40, 21)
    truth, _ = _truth(arm, None, 22)
    fit = _distances(truth, q, _pairs(40, 400, 23), sigma, seed=24)
    res = identify(arm, fit, "all")
    assert res.converged
    held = _distances(truth, _poses(arm, 60, 25), _pairs(60, 500, 26), sigma, seed=27)
    rms = float(np.sqrt(np.mean(heldout_residuals(arm, res, held) ** 2)))
    assert abs(rms / sigma - 1) < 0.15, rms / sigma
    assert abs(res.blocks[0].noise_sigmas["distance"] / sigma - 1) < 0.15


def test_unknown_bar_length_is_a_nuisance_parameter(arm):
    q = _poses(arm, 30, 31)
    pairs = _pairs(30, 150, 32)
    base = _base_set(arm, _distances(arm, q, pairs), "all")
    truth, _ = _truth(arm, base, 33)
    known = _distances(truth, q, pairs)
    bar = 0.4
    res = identify(arm, DistanceData(q, pairs, known.length - bar, length_known=False), "all")
    assert res.converged and "bar_length" in res.names
    assert res.units[res.names.index("bar_length")] == "m"
    # the readings' spread still fixes the scale: the bar itself is found
    assert abs(res.nuisance["bar_length"] - bar) < 1e-6
    assert res.to_dict()["nuisance"]["bar_length"] == res.nuisance["bar_length"]


# ----------------------------------------------------------------------------- planes


def _plane_spec(model):
    """Plane contacts fix no scale (a larger arm touching farther planes fits as well) and cannot tell d6 from
    the tool point: the longest length and d6 are left out, so the base set has no arbitrary choice left."""
    lengths = [n for n, u in zip(model.parameter_names, model.parameter_units) if u == "m" and n[0] in "ad"]
    longest = max(lengths, key=lambda n: abs(model.parameters[model.parameter_index(n)]))
    return f"dh,tool,-d6,-{longest}"


@pytest.mark.slow
def test_plane_contacts_recover_arm_and_planes(arm):
    spec = _plane_spec(arm)  # the base frame is the planes' frame: the planes are identified in it
    nominal_contacts, _ = _contacts(arm, 20, 41)
    base = _base_set(arm, nominal_contacts, spec)
    truth, phi = _truth(arm, base, 42)
    contacts, offsets = _contacts(truth, 20, 43)
    res = identify(arm, contacts, spec)
    assert res.converged and res.rms_residual < 1e-12
    assert any("fix no scale" in w for w in res.warnings)
    assert [n for n in res.names if n in arm.parameter_names] == base
    assert {"plane_floor_u", "plane_wall_d", "plane_ramp_v"} <= set(res.names)
    for n in base:
        i = arm.parameter_index(n)
        assert abs(res.parameters[i] - phi[i]) < 1e-9, n
    planes = res.planes()
    for k, name in enumerate(contacts.names):
        normal, offset = planes[name]
        np.testing.assert_allclose(normal, NORMALS[k], atol=1e-9)
        assert abs(offset - offsets[k]) < 1e-9
    held, _ = _contacts(truth, 5, 44, offsets)
    np.testing.assert_allclose(heldout_residuals(arm, res, held), 0.0, atol=1e-9)


def test_plane_contacts_recover_the_ur5e_whose_joints_2_to_4_are_parallel():
    """d2, d3 and d4 of the UR5e move the tool along parallel axes: the data determine their sum only.
    With the as-built tilts of those axes, holding d2 or d4 gives two equivalent arms whose other
    parameters differ at second order (theta2..4, a3 by 1e-6): the held ones are chosen once, at the
    start, and not swapped at the solution, so an arm built in the start's base set is recovered."""
    ur5e = load_builtin("ur5e")
    spec = "dh,tool,-d6,-a2"  # a2 fixes the scale
    base = _base_set(ur5e, _contacts(ur5e, 16, 41)[0], spec)
    assert "d2" in base and "d3" not in base and "d4" not in base
    truth, phi = _truth(ur5e, base, 42)
    contacts, offsets = _contacts(truth, 16, 43)
    res = identify(ur5e, contacts, spec)
    assert res.converged and res.rms_residual < 1e-12
    robot = [n for n in res.names if n in ur5e.parameter_names]
    assert set(base) <= set(robot) and {"d3", "d4"} <= set(res.unidentifiable)
    assert not any("-d2" in r for r in res.base_set_rounds)
    combo = res.identifiability.combinations["d2"]
    assert combo["d3"] == pytest.approx(1.0, abs=1e-2) and combo["d4"] == pytest.approx(1.0, abs=1e-2)
    assert any("d2 + 1 d3 + 1 d4" in w for w in res.warnings)
    for n in robot:
        i = ur5e.parameter_index(n)
        assert abs(res.parameters[i] - phi[i]) < 1e-9, n
    for k, (normal, offset) in enumerate(res.planes()[name] for name in contacts.names):
        np.testing.assert_allclose(normal, NORMALS[k], atol=1e-9)
        assert abs(offset - offsets[k]) < 1e-9


@pytest.mark.slow
def test_points_with_plane_contacts_lower_the_standard_errors(arm):
    truth, _ = _truth(arm, _base_set(arm, _contacts(arm, 20, 50)[0], "dh,tool,-d6"), 51)
    sigma = 1e-5
    contacts, _ = _contacts(truth, 20, 54)
    spec = _base_set(arm, contacts, _plane_spec(arm))  # what the contacts determine: the same set in all fits
    q = _poses(arm, 20, 52)
    points = Measurements(q, forward_kinematics(truth, q)[:, :3, 3]).with_noise(sigma, seed=53)
    kw = dict(prior="off", noise_sigma=1.0)
    alone_p = identify(arm, (points, 1 / sigma**2), spec, **kw)
    alone_c = identify(arm, (contacts, 1 / sigma**2), spec, **kw)
    both = identify(arm, [(points, 1 / sigma**2), (contacts, 1 / sigma**2)], spec, **kw)
    assert [b.kind for b in both.blocks] == ["point", "plane"]
    assert alone_p.names == spec and both.names == alone_c.names
    std = dict(zip(both.names, both.std))
    for alone in (alone_p, alone_c):
        for n, s in zip(alone.names, alone.std):
            assert std[n] <= s * (1 + 1e-9), n
    # without weights, every block's noise is estimated from its own residuals
    free = identify(arm, [points, contacts], "dh,tool,-d6")
    assert set(free.noise_sigmas) == {"position", "plane"}
    assert abs(free.blocks[0].noise_sigmas["position"] / sigma - 1) < 0.3


# ----------------------------------------------------------------------------- bad input


def test_bad_distance_and_plane_input(arm):
    q = _poses(arm, 5, 61)
    with pytest.raises(DataError, match="pair 1 names pose"):
        identify(arm, DistanceData(q, [[0, 1], [2, 7]], [0.1, 0.2]), "all")
    with pytest.raises(DataError, match="plane 'b' has 2 contacts"):
        identify(arm, PlaneContacts(q, [0, 0, 0, 1, 1], ("a", "b")), "all")
    with pytest.raises(DataError, match="4 joint columns"):
        identify(arm, DistanceData(q[:, :4], [[0, 1]], [0.1]), "all")
    with pytest.raises(DataError, match=r"data=\[1\]"):
        identify(arm, [DistanceData(q, [[0, 1]], [0.1]), "points"], "all")
    with pytest.raises(DataError, match="weight"):
        identify(arm, [(DistanceData(q, [[0, 1]], [0.1]), -1.0)], "all")
    with pytest.raises(DataError, match="weights= and covariance="):
        identify(arm, DistanceData(q, [[0, 1]], [0.1]), "all", weights=[1, 1, 1])
    with pytest.raises(ParameterError, match="plane_nope"):
        identify(arm, PlaneContacts(q[:3], [0, 0, 0], ("a",)), "plane_nope")
    from robotcal.workflow import calibrate

    with pytest.raises(DataError, match=r"data=\[1\] is a str"):
        calibrate(arm, [DistanceData(q, [[0, 1]], [0.1]), "points"], "all")
    with pytest.raises(DataError, match="4 joint columns"):
        calibrate(arm, PlaneContacts(q[:, :4], [0, 0, 0, 0, 0], ("a",)), "all", holdout=0)
    with pytest.raises(DataError, match="lie on a line"):
        identify(arm, PlaneContacts(np.repeat(q[:1], 3, axis=0), [0, 0, 0], ("a",)), "d*")
    with pytest.raises(DataError, match="result="):
        heldout_residuals(arm, None, DistanceData(q, [[0, 1]], [0.1], length_known=False))


# ----------------------------------------------------------------------------- calibrate


def test_calibrate_distance_and_plane_data(arm):
    import json

    from robotcal.workflow import calibrate

    sigma = 1e-5
    q = _poses(arm, 40, 71)
    truth, _ = _truth(arm, None, 72)
    data = _distances(truth, q, _pairs(40, 400, 73), sigma, seed=74)
    c = calibrate(arm, data, "all", holdout=0.25, seed=3)
    hold = c.holdout.comparison
    assert c.holdout.method == "holdout" and hold.kind == "distance" and hold.count == 100
    assert hold.verdict == "better"
    assert abs(hold.after.rms * 1e-3 / sigma - 1) < 0.25  # 100 held-out pairs
    assert {f"base_{f}" for f in ("x", "y", "z", "rx", "ry", "rz")} <= set(c.result.unidentifiable)
    assert not c.registered and c.before.names == ["tool_x", "tool_y", "tool_z"]
    json.dumps(c.to_dict(), allow_nan=False)
    with pytest.raises(DataError, match="parameters="):
        calibrate(arm, data, "auto")
    with pytest.raises(DataError, match="folds="):
        calibrate(arm, data, "all", folds=3)
    contacts, _ = _contacts(truth, 12, 75)
    spec = _plane_spec(arm)
    c = calibrate(arm, [contacts, data], spec, holdout=0.25, seed=3)
    kinds = [b.kind for b in c.holdout.blocks]
    assert kinds == ["plane", "distance"] and c.holdout.blocks[0].count == 9  # 3 of 12 per plane
    assert [b.kind for b in c.result.blocks] == ["plane", "distance"]
    d = c.to_dict()
    nominal = {p["name"]: p["nominal"] for p in d["parameters"]}
    assert "plane_floor_d" in nominal and json.dumps(d, allow_nan=False)


@pytest.mark.slow
def test_losses_by_name_or_callable(arm):
    from robotcal.identification import LOSSES

    q = _poses(arm, 20, 81)
    truth, _ = _truth(arm, None, 82)
    data = _distances(truth, q, _pairs(20, 100, 83), 1e-5, seed=84)
    length = data.length.copy()
    length[:4] += 5e-3  # four bad readings
    bad = DistanceData(data.q, data.pairs, length)
    named = identify(arm, bad, "dh,tool", loss="cauchy")
    mine = identify(arm, bad, "dh,tool", loss=lambda u, c: LOSSES["cauchy"](u, c))
    np.testing.assert_array_equal(named.parameters, mine.parameters)
    assert mine.loss == "<lambda>" and named.outliers[:4].all() and named.outliers.sum() <= 5
    with pytest.raises(DataError, match="unknown loss"):
        identify(arm, bad, "dh,tool", loss="tukey")


def test_pose_mask_fits_the_components_measured(arm):
    q = _poses(arm, 15, 91)
    truth, phi = _truth(arm, _base_set(arm, Measurements(q, forward_kinematics(arm, q)[:, :3, 3]), "dh,tool"), 92)
    T = forward_kinematics(truth, q)
    data = Measurements(q, T[:, :3, 3], orientation=T[:, :3, :3])
    mask = (True, True, False, True, True, True)  # no z reading
    res = identify(arm, PoseModel(data, mask), "dh,tool")
    assert res.converged and res.residuals.shape == (15, 5) and set(res.noise_sigmas) == {"position", "orientation"}
    for n in res.names:
        assert abs(res.parameters[arm.parameter_index(n)] - phi[arm.parameter_index(n)]) < 1e-9, n
    with pytest.raises(DataError, match="mask="):
        PoseModel(data, (False,) * 6)

"""Joint compliance under gravity and payload: the ``compliance`` family (c1..cn, rad/(N m)).

The link-side joint value is the reading plus the deflection ``delta = -C tau(reading + delta)``
(solved at the link side); its derivatives come from the implicit function theorem. Checked here
against the statics and finite differences, identified from kinematic data, and carried by files.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from robotcal import Measurements, forward_kinematics, identify, joint_jacobian, load_model, save_model
from robotcal.core import ModelError
from robotcal.kinematics import Compliance, Payload, gravity_torques, joint_values, parameter_jacobian
from robotcal.params import select_names

HEAVY = Path(__file__).parent / "models" / "kr210-like.yaml"
STIFFNESS = np.array([4e6, 5e6, 3e6, 6e5, 5e5, 3e5])  # N m/rad
LOAD = Payload(150.0, (0.05, -0.02, 0.25))


@pytest.fixture(scope="module")
def heavy():
    return load_model(HEAVY)


def _elastic(model, stiffness=STIFFNESS, payload=LOAD):
    return model.with_family(
        Compliance(values={f"c{i + 1}": 1.0 / k for i, k in enumerate(stiffness)}, payload=payload)
    )


def _poses(model, n, seed):
    lim = model.sampling_limits
    return np.random.default_rng(seed).uniform(lim[:, 0], lim[:, 1], (n, model.n_joints))


def test_the_family_joins_the_vector_and_a_rigid_one_changes_nothing(heavy):
    model = heavy.with_family(Compliance())
    P = len(heavy.parameter_names)
    assert model.parameter_names[P:] == tuple(f"c{i}" for i in range(1, 7))
    assert model.parameter_units[P:] == ("rad/(N m)",) * 6
    # scales: a deflection of 1 mrad at each joint's RMS gravity torque; 1e-6 rad/(N m) where there is none
    # (the vertical axis 1, and axis 6 whose link and load have their centre of mass on it)
    lim = heavy.sampling_limits
    q = np.random.default_rng(0).uniform(lim[:, 0], lim[:, 1], (64, 6))
    rms = np.sqrt(np.mean(gravity_torques(heavy, q) ** 2, axis=0))
    loaded = rms > 1e-9 * rms.max()
    assert loaded.tolist() == [False, True, True, True, True, False]
    np.testing.assert_allclose(model.parameter_scales[P:][loaded] * rms[loaded], 1e-3, rtol=1e-12)
    assert np.all(model.parameter_scales[P:][~loaded] == 1e-6)
    assert select_names(model, "compliance") == [f"c{i}" for i in range(1, 7)]
    assert not set(select_names(model, "all")) & set(model.parameter_names[P:])  # asked for by name
    q = _poses(heavy, 10, 0)
    np.testing.assert_array_equal(forward_kinematics(model, q), forward_kinematics(heavy, q))


def test_the_deflection_is_the_link_side_equilibrium(heavy):
    model = _elastic(heavy)
    q = _poses(heavy, 30, 1)
    v = joint_values(model, q)
    tau = gravity_torques(heavy, v, payload=LOAD)  # at the link side
    np.testing.assert_allclose(v - q, -tau / STIFFNESS, rtol=0, atol=1e-15)
    assert np.abs(v - q)[:, 1].max() > 1e-3  # the shoulder sags by milliradians
    sag = np.linalg.norm(forward_kinematics(model, q)[:, :3, 3] - forward_kinematics(heavy, q)[:, :3, 3], axis=1)
    assert sag.max() > 3e-3  # millimetres at the tool
    # evaluating tau at the reading errs by a fraction c |dtau/dq| of the deflection (second order)
    first = -gravity_torques(heavy, q, payload=LOAD) / STIFFNESS
    gap = np.abs(first - (v - q)).max() / np.abs(v - q).max()
    assert 1e-5 < gap < 1e-2


def test_jacobians_against_finite_differences(heavy):
    model = _elastic(heavy)
    q = _poses(heavy, 25, 2)
    phi = model.parameters
    T, J = parameter_jacobian(model, q, phi)
    for name in ("c2", "c3", "c4", "c5", "d4", "theta2", "tool_z"):
        i = model.parameter_index(name)
        h = 1e-9 if name.startswith("c") else 1e-6
        e = np.zeros(len(phi))
        e[i] = h
        fd = (forward_kinematics(model, q, phi + e)[:, :3, 3] - forward_kinematics(model, q, phi - e)[:, :3, 3]) / (
            2 * h
        )
        scale = np.abs(J[:, :3, i]).max()
        assert scale > 0
        np.testing.assert_allclose(J[:, :3, i], fd, rtol=0, atol=1e-6 * scale)
    # the joint Jacobian takes every reading's effect on every deflection (the coupled rate)
    _, Jq = joint_jacobian(model, q)
    for k in range(6):
        d = np.zeros(6)
        d[k] = 1e-6
        fd = (forward_kinematics(model, q + d)[:, :3, 3] - forward_kinematics(model, q - d)[:, :3, 3]) / 2e-6
        np.testing.assert_allclose(Jq[:, :3, k], fd, rtol=0, atol=1e-8)
    assert np.abs(Jq - joint_jacobian(heavy, q)[1]).max() > 1e-4  # not the rigid arm's


@pytest.mark.slow
def test_identify_recovers_the_compliances_and_checks_its_jacobian(heavy):
    truth = _elastic(heavy)
    q = _poses(heavy, 80, 3)
    data = Measurements(q, forward_kinematics(truth, q)[:, :3, 3])
    res = identify(heavy.with_family(Compliance(payload=LOAD)), data, "dh,compliance", check_jacobian=True)
    assert res.converged and res.jacobian_check["relative_error"] < 1e-6
    got = dict(zip(res.names, np.asarray(res.identified)))
    # c1 (a vertical axis: no gravity torque) is not identifiable from tool positions, and is left out
    # by name; c6 is, barely (the flange point lies on axis 6: only the payload turning with it, which
    # loads axes 4 and 5, moves the point)
    assert "c1" not in got and "c1" in res.unidentifiable and {"c2", "c3", "c4", "c5", "c6"} <= set(got)
    for i in range(2, 7):
        assert abs(1.0 / got[f"c{i}"] / STIFFNESS[i - 1] - 1) < 1e-5, (i, got)
    # started from an elastic model (the Newton solution and the implicit derivatives, not c = 0's shortcut)
    softer = _elastic(heavy, STIFFNESS / 2)
    again = identify(softer, data, "dh,compliance", check_jacobian=True)
    # the worst column is c6's, 1000 times smaller than c2's (the flange point is on axis 6: only the coupling
    # of the deflections moves it): the check's differences lose digits there (at a step 100 times larger: 8e-7)
    assert again.converged and again.jacobian_check["relative_error"] < 1e-4
    assert again.rms_residual < 1e-8  # m


def test_a_model_without_inertials_is_refused_naming_the_link(heavy):
    joints = list(heavy.joints)
    joints[2] = replace(joints[2], inertial=None)
    bare = replace(heavy, joints=tuple(joints))
    with pytest.raises(ModelError, match=r"compliance needs the mass of every moving link.*joint 'a3'.* no inertial"):
        bare.with_family(Compliance())


def test_the_robot_file_carries_the_compliances_and_the_payload(heavy, tmp_path):
    model = _elastic(heavy)
    save_model(model, tmp_path / "arm.yaml")
    text = (tmp_path / "arm.yaml").read_text(encoding="utf-8")
    assert "compliance" in text and "payload" in text
    back = load_model(tmp_path / "arm.yaml")
    fam = back.family("compliance")
    assert fam == model.family("compliance") and fam.payload == LOAD
    q = _poses(heavy, 10, 4)
    np.testing.assert_array_equal(forward_kinematics(back, q), forward_kinematics(model, q))
    head, tail = text.split("families:")
    bad = head + "families:" + tail.replace("mass: 150.0", "mass: -1.0")
    assert bad != text
    (tmp_path / "bad.yaml").write_text(bad, encoding="utf-8")
    with pytest.raises(ModelError, match=r"families\[1\].*mass must be a finite non-negative number"):
        load_model(tmp_path / "bad.yaml")

"""The dynamic parameters as parameter families: names, units, scales, nominal values from the
inertials, no kinematic contribution, and folding back into the inertials written to YAML, URDF, MJCF."""

from __future__ import annotations

import numpy as np
import pytest

from robotcal.core import ModelError, RobotcalWarning
from robotcal.io import build_spec, load_builtin, load_model, read_urdf, save_model, urdf_string
from robotcal.kinematics import forward_kinematics, joint_torques, parameter_jacobian
from robotcal.model import (
    INERTIA_FIELDS,
    Inertial,
    dynamic_names,
    inertial_parameters,
    mass_properties,
    standard_parameters,
    with_dynamics,
)
from robotcal.params import select_names


@pytest.fixture(scope="module")
def arm():
    return with_dynamics(load_builtin("ur5e"), values={"fv2": 3.5, "fc2": 1.25, "fo2": -0.5, "Ia2": 0.2})


def test_names_units_scales_and_nominal_values(arm):
    base = load_builtin("ur5e")
    dyn = dynamic_names(base)
    assert arm.parameter_names[: len(base.parameter_names)] == base.parameter_names
    assert arm.parameter_names[len(base.parameter_names) :] == dyn and len(dyn) == 6 * 14
    np.testing.assert_array_equal(arm.parameters[-84:], inertial_parameters(arm))
    j = base.joints[1].inertial
    m, c = j.mass, np.array(j.com)
    # Ixx about the link origin: the centre's plus m (cy^2 + cz^2); Ixy: the centre's minus m cx cy
    expect = [m, *(m * c), j.inertia[0] + m * (c[1] ** 2 + c[2] ** 2), j.inertia[3] - m * c[0] * c[1]]
    got = [arm.parameters[arm.parameter_index(n)] for n in ("m2", "mx2", "my2", "mz2", "Ixx2", "Ixy2")]
    np.testing.assert_allclose(got, expect, rtol=1e-15)
    assert arm.parameters[arm.parameter_index("fv2")] == 3.5 and arm.parameters[arm.parameter_index("fv1")] == 0.0
    units = dict(zip(arm.parameter_names, arm.parameter_units))
    assert [units[n] for n in ("m1", "mx1", "Izz1", "fv1", "fc1", "fo1", "Ia1")] == [
        "kg", "kg m", "kg m^2", "N m s/rad", "N m", "N m", "kg m^2"
    ]  # fmt: skip
    scales = dict(zip(arm.parameter_names, arm.parameter_scales))
    assert (scales["m3"], scales["my3"], scales["Iyz3"], scales["fc3"], scales["Ia3"]) == (1.0, 0.1, 0.01, 0.1, 0.01)
    assert select_names(arm, "inertia") == [n for n in dyn if n[:2] not in ("fv", "fc", "fo", "Ia")]
    assert select_names(arm, "friction") == list(dyn[60:])
    assert not set(select_names(arm, "all")) & set(dyn)  # a kinematic calibration's `all` leaves them out


def test_no_kinematic_contribution(arm):
    q = np.random.default_rng(0).uniform(-2, 2, (20, 6))
    phi = arm.parameters + np.r_[np.zeros(len(arm.parameters) - 84), np.random.default_rng(1).normal(0, 1, 84)]
    np.testing.assert_array_equal(forward_kinematics(arm, q, phi), forward_kinematics(load_builtin("ur5e"), q))
    _, J = parameter_jacobian(arm, q, phi)
    assert np.all(J[:, :, -84:] == 0.0)


def test_standard_parameters_invert_exactly():
    rng = np.random.default_rng(3)
    for _ in range(20):
        m, c = rng.uniform(0.1, 50), rng.uniform(-0.5, 0.5, 3)
        A = rng.normal(size=(3, 3))
        Ic = A @ A.T + 0.1 * np.eye(3)
        six = (Ic[0, 0], Ic[1, 1], Ic[2, 2], Ic[0, 1], Ic[0, 2], Ic[1, 2])
        phi = standard_parameters(m, c, six)
        back = mass_properties(phi)
        assert back is not None
        np.testing.assert_allclose(back[0], m, rtol=1e-15)
        np.testing.assert_allclose(back[1], c, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(back[2], six, rtol=1e-10, atol=1e-14 * np.abs(six).max())
    assert mass_properties(np.r_[0.0, np.ones(9)]) is None and mass_properties(np.r_[-1.0, np.ones(9)]) is None


def test_folded_into_inertials_and_written_to_yaml_urdf_mjcf(arm, tmp_path):
    rng = np.random.default_rng(4)
    new = {}
    for i in range(1, 7):  # a physical change of every link: mass, centre of mass and inertia
        m, c = rng.uniform(0.5, 8), rng.uniform(-0.1, 0.1, 3)
        R = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        Ic = R @ np.diag(rng.uniform(0.01, 0.019, 3)) @ R.T  # principal moments within the triangle inequality
        new |= dict(
            zip(
                [f"{f}{i}" for f in INERTIA_FIELDS],
                standard_parameters(m, c, np.r_[np.diag(Ic), Ic[0, 1], Ic[0, 2], Ic[1, 2]]),
            )
        )
    built = arm.with_parameters(new)
    want = np.array([new[n] for n in dynamic_names(arm)[:60]])
    np.testing.assert_allclose(inertial_parameters(built)[:60], want, rtol=1e-12, atol=1e-15)
    assert built.joints[0].inertial == Inertial(*mass_properties(want[:10]))  # type: ignore[misc]
    np.testing.assert_array_equal(inertial_parameters(built)[60:], inertial_parameters(arm)[60:])  # friction kept
    # YAML: inertials and the friction family's values, read back
    save_model(built, tmp_path / "dyn.yaml")
    back = load_model(tmp_path / "dyn.yaml")
    assert back.parameter_names == built.parameter_names
    np.testing.assert_allclose(back.parameters, built.parameters, rtol=1e-13, atol=1e-15)
    # URDF: the inertials, and fv, fc as <dynamics>
    with pytest.warns(RobotcalWarning, match=r"no rotor inertia \(armature\).*'shoulder_lift' \(Ia2 = 0.2\)"):
        text = urdf_string(built)  # which says once that it drops the armature and the offset
    assert '<dynamics damping="3.5" friction="1.25" />' in text
    (tmp_path / "dyn.urdf").write_text(text)
    urdf = read_urdf(tmp_path / "dyn.urdf")  # its link frames are the URDF's: compare the rigid-body torques
    states = np.random.default_rng(5).normal(0, 1.5, (3, 50, 6))
    tau = joint_torques(built, *states, friction=False)
    np.testing.assert_allclose(
        joint_torques(urdf, *states, friction=False), tau, rtol=0, atol=1e-10 * np.abs(tau).max()
    )
    # MJCF: the bodies' masses and inertias, and damping, frictionloss and armature per joint
    mj = build_spec(built).compile()
    np.testing.assert_allclose(mj.body_mass[2:], want[::10], rtol=1e-12)
    assert (mj.dof_damping[1], mj.dof_frictionloss[1], mj.dof_armature[1]) == (3.5, 1.25, 0.2)
    assert (mj.dof_damping[0], mj.dof_frictionloss[0], mj.dof_armature[0]) == (0.0, 0.0, 0.0)


def test_a_non_physical_link_keeps_its_values_in_the_family(arm, tmp_path):
    values = dict(zip(dynamic_names(arm)[:10], [-0.5, 0.1, 0.0, 0.2, 1.0, 0.0, 0.0, 1.0, 0.0, 1.0]))
    values |= {"m2": 2.0, "Izz2": 5.0}  # positive mass, but Izz above Ixx + Iyy about the centre
    built = arm.with_parameters(values)
    assert built.joints[0].inertial is None and built.joints[1].inertial is None and built.joints[2].inertial
    want = {n: values.get(n, v) for n, v in zip(dynamic_names(arm)[:20], inertial_parameters(arm)[:20])}
    assert dict(built.family("inertia").values) == want
    np.testing.assert_array_equal(inertial_parameters(built)[:20], list(want.values()))
    save_model(built, tmp_path / "neg.yaml")
    np.testing.assert_array_equal(inertial_parameters(load_model(tmp_path / "neg.yaml"))[:20], list(want.values()))


def test_bad_friction_values_and_missing_inertials_are_named():
    with pytest.raises(ModelError, match="values= names no friction parameter: fv9"):
        with_dynamics(load_builtin("ur5e"), values={"fv9": 1.0})
    bare = load_model("tests/models/torso-arm.yaml")
    with pytest.raises(ModelError, match=r"'torso_lift'.*no inertial"):
        inertial_parameters(bare)
    np.testing.assert_array_equal(inertial_parameters(with_dynamics(bare)), 0.0)  # the family starts at zero

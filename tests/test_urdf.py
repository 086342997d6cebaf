"""URDF in and out."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import measure, perturbed, random_model
from robotcal import forward_kinematics, identify, load_builtin
from robotcal.core import ModelError, axis_angle_matrix, xyz_rpy_to_matrix
from robotcal.design import candidate_poses
from robotcal.io import read_urdf, urdf_string

ARM = """<?xml version="1.0"?>
<robot name="three">
  <link name="world"/>
  <link name="base"><visual><geometry><mesh filename="package://missing/meshes/base.stl"/></geometry></visual></link>
  <link name="l1"><inertial><origin xyz="0 0 0.1" rpy="0 0 0"/><mass value="2"/>
    <inertia ixx="0.02" iyy="0.02" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><geometry><mesh filename="package://missing/meshes/l1.dae"/></geometry></collision></link>
  <link name="l2"/>
  <link name="l3"/>
  <link name="flange"/>
  <link name="camera"/>
  <joint name="mount" type="fixed"><parent link="world"/><child link="base"/><origin xyz="0.1 0 0.5" rpy="0 0 1.5707963"/></joint>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.2"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="1"/></joint>
  <joint name="j2" type="continuous"><parent link="l1"/><child link="l2"/><origin xyz="0 0.05 0.3" rpy="0.3 0 0"/><axis xyz="0 1 0"/></joint>
  <joint name="j3" type="prismatic"><parent link="l2"/><child link="l3"/><origin xyz="0.4 0 0" rpy="0 0.2 0"/><axis xyz="1 0 0"/>
    <limit lower="-0.1" upper="0.2" effort="10" velocity="1"/></joint>
  <joint name="to_flange" type="fixed"><parent link="l3"/><child link="flange"/><origin xyz="0 0 0.08" rpy="0 0 0.5"/></joint>
  <joint name="cam" type="fixed"><parent link="l1"/><child link="camera"/><origin xyz="0.1 0 0"/></joint>
</robot>
"""


def _hand_fk(q):
    """The same chain, multiplied out by hand."""
    T = xyz_rpy_to_matrix([0.1, 0, 0.5], [0, 0, 1.5707963])
    T = T @ xyz_rpy_to_matrix([0, 0, 0.2], [0, 0, 0]) @ _rot([0, 0, 1], q[0])
    T = T @ xyz_rpy_to_matrix([0, 0.05, 0.3], [0.3, 0, 0]) @ _rot([0, 1, 0], q[1])
    T = T @ xyz_rpy_to_matrix([0.4, 0, 0], [0, 0.2, 0]) @ xyz_rpy_to_matrix([q[2], 0, 0], [0, 0, 0])
    return T @ xyz_rpy_to_matrix([0, 0, 0.08], [0, 0, 0.5])


def _rot(axis, angle):
    T = np.eye(4)
    T[:3, :3] = axis_angle_matrix(axis, angle)
    return T


@pytest.fixture()
def arm_file(tmp_path):
    p = tmp_path / "three.urdf"
    p.write_text(ARM)
    return p


def test_urdf_without_meshes_loads_with_its_kinematics(arm_file):
    model = read_urdf(arm_file, base_link="world", tip_link="flange")
    assert model.joint_names == ("j1", "j2", "j3")
    assert [j.type for j in model.joints] == ["revolute", "revolute", "prismatic"]
    assert model.joints[0].limits == (-3.0, 3.0) and model.joints[1].limits == (-np.inf, np.inf)  # continuous
    assert model.joints[0].inertial.mass == 2.0
    q = np.random.default_rng(0).uniform(-0.1, 0.1, (50, 3))
    np.testing.assert_allclose(forward_kinematics(model, q), np.array([_hand_fk(qk) for qk in q]), atol=1e-12)
    assert "x1" in model.parameter_names and "rz3" in model.parameter_names and "d3" in model.parameter_names


def test_urdf_without_meshes_calibrates(arm_file):
    model = read_urdf(arm_file, base_link="world", tip_link="flange")
    truth = perturbed(model, np.random.default_rng(1))
    q = candidate_poses(model, 40, seed=2, min_sigma_ratio=0.0)
    res = identify(model, measure(truth, q), "all")
    assert res.converged and res.unidentifiable  # origin errors overlap: a base set is solved
    held = candidate_poses(model, 100, seed=3, min_sigma_ratio=0.0)
    err = forward_kinematics(res.calibrated_model(model), held)[:, :3, 3] - forward_kinematics(truth, held)[:, :3, 3]
    assert np.abs(err).max() < 1e-9


@pytest.mark.parametrize("kind", ["mdh", "dh", "hayati", "urdf", "ur5e"])
def test_exported_urdf_has_the_same_kinematics(tmp_path, kind):
    rng = np.random.default_rng(4)
    if kind == "ur5e":
        model = perturbed(load_builtin("ur5e"), rng)
    elif kind == "hayati":
        model = random_model(rng, 6, "dh", (4,), (1, 2))
    else:
        model = random_model(rng, 6, kind, (2,))
    path = tmp_path / "out.urdf"
    path.write_text(urdf_string(model))
    back = read_urdf(path, tip_link="tool")
    q = rng.uniform(model.joint_limits[:, 0], model.joint_limits[:, 1], (300, model.n_joints))
    T, Tb = forward_kinematics(model, q), forward_kinematics(back, q)
    assert np.abs(T[:, :3, 3] - Tb[:, :3, 3]).max() < 1e-9
    assert np.abs(T[:, :3, :3] - Tb[:, :3, :3]).max() < 1e-9
    masses = [j.inertial.mass for j in model.joints if j.inertial]
    assert [j.inertial.mass for j in back.joints if j.inertial] == pytest.approx(masses)


def test_unsafe_or_broken_urdf_is_refused(tmp_path):
    bomb = tmp_path / "bomb.urdf"
    bomb.write_text('<?xml version="1.0"?><!DOCTYPE r [<!ENTITY a "aaaa"><!ENTITY b "&a;&a;&a;">]><robot name="&b;"/>')
    with pytest.raises(ModelError, match="refused unsafe XML"):
        read_urdf(bomb)
    ext = tmp_path / "ext.urdf"
    ext.write_text('<?xml version="1.0"?><!DOCTYPE r [<!ENTITY e SYSTEM "file:///etc/passwd">]><robot name="&e;"/>')
    with pytest.raises(ModelError, match="refused unsafe XML"):
        read_urdf(ext)
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot><link name='a'>")
    with pytest.raises(ModelError, match="not valid XML"):
        read_urdf(bad)
    with pytest.raises(ModelError, match="no such URDF file"):
        read_urdf(tmp_path / "none.urdf")


def test_chain_choice_errors(arm_file):
    # the camera is a fixed frame beside the chain, no branch of moving joints: the chain is world -> flange
    auto = read_urdf(arm_file)
    assert auto.joint_names == ("j1", "j2", "j3") and auto.description.endswith("chain world -> flange")
    q = np.random.default_rng(0).uniform(-0.1, 0.1, (5, 3))
    np.testing.assert_allclose(forward_kinematics(auto, q), np.array([_hand_fk(qk) for qk in q]), atol=1e-12)
    two = arm_file.with_name("two.urdf")  # a second arm of 3 joints on the base: a real choice, refused
    extra = "".join(
        f'<link name="b{i}"/><joint name="k{i}" type="revolute"><parent link="{"base" if i == 1 else f"b{i - 1}"}"/>'
        f'<child link="b{i}"/><axis xyz="0 0 1"/><limit lower="-1" upper="1"/></joint>'
        for i in (1, 2, 3)
    )
    two.write_text(ARM.replace("</robot>", extra + "</robot>"))
    with pytest.raises(
        ModelError,
        match=r"below 'world', 2 branches of 3, 3 moving joints leave 'base', ending in 'flange', 'b3'.*tip_link=",
    ):
        read_urdf(two)
    with pytest.raises(ModelError, match="tip link 'nope' is not in the file"):
        read_urdf(arm_file, tip_link="nope")
    with pytest.raises(ModelError, match="is not below base link"):
        read_urdf(arm_file, base_link="l2", tip_link="camera")

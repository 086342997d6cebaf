"""Mimic joints: ignored outside the chain, followers of their leader inside it."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import measure
from robotcal import forward_kinematics, identify
from robotcal.core import ModelError, axis_angle_matrix, xyz_rpy_to_matrix
from robotcal.io import load_model, mjcf_xml, read_mjcf, read_urdf, save_model, urdf_string
from robotcal.kinematics import joint_jacobian, joint_values, link_frames, parameter_jacobian
from robotcal.simulation import Simulator

_IN = '<inertial><origin xyz="{c}"/><mass value="{m}"/><inertia ixx="{i}" iyy="{i}" izz="{i}" ixy="0" ixz="0" iyz="0"/></inertial>'


def _link(name: str, c: str = "0 0 0.05", m: float = 1.0, i: float = 0.01) -> str:
    return f'<link name="{name}">{_IN.format(c=c, m=m, i=i)}</link>'


# A 4-joint arm whose third joint follows the second (a parallelogram-like coupling, as on the
# ABB IRB 5400), a continuous wrist, and a two-finger gripper whose second finger mimics the first.
ARM = f"""<?xml version="1.0"?>
<robot name="mimic-arm">
  <link name="base"/>{_link("l1", "0 0 0.1", 3, 0.03)}{_link("l2", "0.15 0 0", 2, 0.02)}{_link("l3", "0.15 0 0", 1.5)}
  {_link("l4", "0 0 0.05", 0.5, 0.002)}<link name="tool0"/><link name="finger_l"/><link name="finger_r"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.3"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.2"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/><origin xyz="0.3 0 0" rpy="0 0.1 0"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/><mimic joint="j2" multiplier="-0.5" offset="0.2"/></joint>
  <joint name="j4" type="continuous"><parent link="l3"/><child link="l4"/><origin xyz="0.3 0 0"/><axis xyz="1 0 0"/></joint>
  <joint name="flange" type="fixed"><parent link="l4"/><child link="tool0"/><origin xyz="0.05 0.25 0.15"/></joint>
  <joint name="finger_l_joint" type="prismatic"><parent link="tool0"/><child link="finger_l"/><axis xyz="0 1 0"/>
    <limit lower="0" upper="0.04" effort="1" velocity="1"/></joint>
  <joint name="finger_r_joint" type="prismatic"><parent link="tool0"/><child link="finger_r"/><axis xyz="0 -1 0"/>
    <limit lower="0" upper="0.04" effort="1" velocity="1"/><mimic joint="finger_l_joint"/></joint>
</robot>
"""


@pytest.fixture()
def arm(tmp_path):
    p = tmp_path / "arm.urdf"
    p.write_text(ARM)
    return read_urdf(p, tip_link="tool0"), p


def _rot(axis, angle):
    T = np.eye(4)
    T[:3, :3] = axis_angle_matrix(axis, angle)
    return T


def test_finger_mimic_outside_the_chain_is_ignored_and_the_follower_is_no_column(arm):
    model, _ = arm
    assert model.joint_names == ("j1", "j2", "j4") and model.n_joints == 3  # the columns of q
    assert [j.name for j in model.joints] == ["j1", "j2", "j3", "j4"]  # the rows of the chain
    assert model.joints[2].mimic.joint == "j2" and model.joints[2].mimic.multiplier == -0.5
    assert model.joints[2].theta == 0.2  # the mimic offset is the row's joint offset
    assert "mimic3" in model.parameter_names and model.parameter_units[model.parameter_index("mimic3")] == "1"
    assert model.joint_limits[2].tolist() == [-np.inf, np.inf]  # continuous: no silent +-pi
    q = np.array([[0.3, -0.7, 3.5], [-1.0, 0.4, -2.0]])  # 3.5 rad = 200 degrees on the continuous joint
    for qk, T in zip(q, forward_kinematics(model, q)):
        q3 = -0.5 * qk[1] + 0.2
        E = (
            xyz_rpy_to_matrix([0, 0, 0.3], [0, 0, 0])
            @ _rot([0, 0, 1], qk[0])
            @ xyz_rpy_to_matrix([0, 0, 0.2], [0, 0, 0])
            @ _rot([0, 1, 0], qk[1])
            @ xyz_rpy_to_matrix([0.3, 0, 0], [0, 0.1, 0])
            @ _rot([0, 1, 0], q3)
            @ xyz_rpy_to_matrix([0.3, 0, 0], [0, 0, 0])
            @ _rot([1, 0, 0], qk[2])
            @ xyz_rpy_to_matrix([0.05, 0.25, 0.15], [0, 0, 0])
        )
        np.testing.assert_allclose(T, E, atol=1e-12)
    np.testing.assert_allclose(joint_values(model, q)[:, 2], -0.5 * q[:, 1])  # the offset is applied by the row
    assert link_frames(model, q).shape == (2, 4, 4, 4)


def test_mimic_jacobians_match_finite_differences(arm):
    model, _ = arm
    rng = np.random.default_rng(3)
    phi = model.parameters + rng.normal(0, 0.05, len(model.parameter_names))
    q = rng.uniform(-1.5, 1.5, (20, 3))
    _, J = parameter_jacobian(model, q, phi)
    h = 1e-6
    for name in ("mimic3", "theta3", "ry3", "theta2"):
        k = model.parameter_index(name)
        e = np.zeros_like(phi)
        e[k] = h
        fd = (forward_kinematics(model, q, phi + e)[:, :3, 3] - forward_kinematics(model, q, phi - e)[:, :3, 3]) / (
            2 * h
        )
        assert np.abs(fd - J[:, :3, k]).max() < 1e-6 * max(1.0, np.abs(fd).max()), name
    _, Jq = joint_jacobian(model, q, phi)
    for c in range(3):
        dq = np.zeros(3)
        dq[c] = h
        fd = (forward_kinematics(model, q + dq, phi)[:, :3, 3] - forward_kinematics(model, q - dq, phi)[:, :3, 3]) / (
            2 * h
        )
        assert np.abs(fd - Jq[:, :3, c]).max() < 1e-8


def test_in_chain_mimic_simulates_and_calibrates_noise_free(arm):
    model, _ = arm
    truth = model.with_parameters({"mimic3": -0.503, "theta3": 0.2 + 2e-3, "theta2": -1e-3, "y3": 1e-3})
    sim = Simulator(truth)
    q = np.random.default_rng(5).uniform(-1.2, 1.2, (14, 3))
    data = sim.settle(q)
    assert data.q.shape == (14, 3)  # the follower is no column of the measurements
    raw = sim.mj_data.qpos  # the physical coupling holds (the equality constraint is soft)
    assert abs(raw[2] - (-0.503) * raw[1]) < 1e-3
    assert np.abs(data.position - forward_kinematics(truth, data.q)[:, :3, 3]).max() < 1e-9
    tool, _ = sim.frames_at(q[:5])
    assert np.abs(tool - forward_kinematics(truth, q[:5])).max() < 1e-9
    res = identify(model, data, "mimic3,theta2,theta3,y3")
    assert res.converged
    got = dict(zip(res.names, res.identified))
    assert abs(got["mimic3"] - (-0.503)) < 1e-9 and abs(got["theta3"] - 0.202) < 1e-9


def test_mimic_is_kept_by_every_export(arm, tmp_path):
    model, _ = arm
    model = model.with_parameters({"mimic3": 0.7, "theta3": -0.1, "z2": 3e-3})
    (tmp_path / "m.urdf").write_text(urdf_string(model))
    (tmp_path / "m.xml").write_text(mjcf_xml(model))
    save_model(model, tmp_path / "m.yaml")
    backs = [
        read_urdf(tmp_path / "m.urdf", tip_link="tool"),
        read_mjcf(tmp_path / "m.xml", tip_site="tool"),
        load_model(tmp_path / "m.yaml"),
    ]
    q = np.random.default_rng(2).uniform(-2, 2, (100, 3))
    for back in backs:
        assert back.joint_names == model.joint_names and back.joints[2].mimic.multiplier == pytest.approx(
            0.7, abs=1e-15
        )
        assert np.abs(forward_kinematics(back, q) - forward_kinematics(model, q)).max() < 1e-9
        assert back.joint_limits[2].tolist() == [-np.inf, np.inf]


def test_mimic_leader_outside_the_chain_names_both_joints(arm):
    _, path = arm
    with pytest.raises(ModelError, match=r"joint 'j3' mimics joint 'j2', which is in the file but not in the chain"):
        read_urdf(path, base_link="l2", tip_link="tool0")


def test_default_chain_is_judged_by_the_tree_not_by_names(arm, tmp_path):
    from robotcal.core import RobotcalNote

    _, path = arm
    with pytest.warns(RobotcalNote, match=r"chain base -> tool0 \(4 moving joints\): the ROS-Industrial"):
        ros = read_urdf(path)  # tool0 names the flange
    assert [j.name for j in ros.joints] == ["j1", "j2", "j3", "j4"] and ros.n_joints == 3
    hand = tmp_path / "hand.urdf"  # no tool0: the two fingers are short branches beside each other
    hand.write_text(ARM.replace("tool0", "hand"))
    with pytest.warns(
        RobotcalNote, match=r"chain base -> hand \(4 moving joints\): side branch\(es\) at 'finger_l', 'finger_r'"
    ):
        m = read_urdf(hand)
    np.testing.assert_allclose(m.tool, ros.tool, atol=1e-15)
    one = tmp_path / "one.urdf"  # a single leaf, through a joint named like a gripper's: it is the arm's last joint
    one.write_text(
        ARM.replace("tool0", "hand").replace('<link name="finger_r"/>', "").split('<joint name="finger_r_joint"')[0]
        + "</robot>"
    )
    with pytest.warns(
        RobotcalNote, match=r"last joint 'finger_l_joint' is named like a gripper's: pass tip_link='hand'"
    ):
        m = read_urdf(one)
    assert [j.name for j in m.joints] == ["j1", "j2", "j3", "j4", "finger_l_joint"]
    assert read_urdf(one, tip_link="hand").n_joints == 3  # when asked for, the arm alone


def test_mjcf_joint_equality_is_a_mimic(tmp_path):
    p = tmp_path / "e.xml"
    p.write_text("""<mujoco><compiler angle="radian"/><worldbody>
      <body name="a" pos="0 0 0.2"><joint name="ja" axis="0 0 1" ref="0.3" range="-1 1"/><geom size="0.05" mass="1"/>
        <body name="b" pos="0.3 0 0"><joint name="jb" axis="0 1 0" ref="0.1"/><geom size="0.05" mass="1"/>
          <site name="tip" pos="0.2 0 0"/></body></body>
      <body name="other"><joint name="jo"/><geom size="0.05" mass="1"/></body></worldbody>
      <equality><joint joint1="jb" joint2="ja" polycoef="0.05 2 0 0 0"/><joint joint1="jo" joint2="ja"/></equality></mujoco>""")
    m = read_mjcf(p, tip_site="tip")
    assert m.joint_names == ("ja",) and m.joints[1].mimic.joint == "ja" and m.joints[1].mimic.multiplier == 2.0
    assert m.joints[1].limits == (-np.inf, np.inf)  # no range: unlimited
    # MuJoCo's law: qb - refb = 0.05 + 2 (qa - refa); the row angle of b is qb - refb
    q = np.array([[0.4], [-0.6]])
    for qa, T in zip(q[:, 0], forward_kinematics(m, q)):
        E = (
            xyz_rpy_to_matrix([0, 0, 0.2], [0, 0, 0])
            @ _rot([0, 0, 1], qa - 0.3)
            @ xyz_rpy_to_matrix([0.3, 0, 0], [0, 0, 0])
            @ _rot([0, 1, 0], 0.05 + 2 * (qa - 0.3))
            @ xyz_rpy_to_matrix([0.2, 0, 0], [0, 0, 0])
        )
        np.testing.assert_allclose(T, E, atol=1e-12)
    p.write_text(p.read_text().replace('joint1="jb" joint2="ja"', 'joint1="jb" joint2="jo"'))
    with pytest.raises(ModelError, match=r"joint 'jb' mimics joint 'jo', which is not in the chain"):
        read_mjcf(p, tip_site="tip")


def test_measurement_and_poses_files_use_the_independent_joints(arm, tmp_path):
    from robotcal.io import read_measurements, read_poses, write_csv, write_poses

    model, _ = arm
    q = np.array([[0.1, 0.2, 3.49], [0.3, -0.4, -3.49]])  # +-200 degrees on the continuous wrist
    write_poses(tmp_path / "p.csv", q, model, angle_unit="deg")
    assert "j1,j2,j4" in (tmp_path / "p.csv").read_text().splitlines()
    np.testing.assert_allclose(read_poses(tmp_path / "p.csv", model), q, atol=1e-12)
    write_csv(tmp_path / "m.csv", measure(model, q), model, angle_unit="deg")
    data, _ = read_measurements(tmp_path / "m.csv", model)
    np.testing.assert_allclose(data.q, q, atol=1e-12)


def test_mjcf_automatic_chain_leaves_a_gripper_out_by_its_place_in_the_tree(tmp_path):
    from robotcal.core import RobotcalNote

    arm = (
        '<body name="link1"><joint name="j1" axis="0 0 1"/><geom size="0.05" mass="1"/>'
        '<body name="hand" pos="0.3 0 0"><geom size="0.03" mass="0.5"/>{}</body></body>'
    )
    finger = '<body name="{0}" pos="0 0.02 0"><joint name="{0}_joint" type="slide" axis="0 1 0" range="0 0.04"/><geom size="0.01" mass="0.05"/></body>'
    p = tmp_path / "g.xml"
    p.write_text(
        f"<mujoco><worldbody>{arm.format(finger.format('left_finger') + finger.format('right_finger'))}</worldbody></mujoco>"
    )
    with pytest.warns(
        RobotcalNote,
        match=r"chain the world -> 'hand' \(1 moving joints\): side branch\(es\) at 'left_finger', 'right_finger'",
    ):
        m = read_mjcf(p)
    assert m.joint_names == ("j1",)
    np.testing.assert_allclose(m.tool[:3, 3], [0.3, 0.0, 0.0], atol=1e-12)
    p.write_text(f"<mujoco><worldbody>{arm.format(finger.format('left_finger'))}</worldbody></mujoco>")
    with pytest.warns(
        RobotcalNote, match=r"last joint 'left_finger_joint' is named like a gripper's: pass tip_link='hand'"
    ):
        assert read_mjcf(p).joint_names == ("j1", "left_finger_joint")  # a single chain: the joint is the arm's
    assert read_mjcf(p, tip_body="hand").joint_names == ("j1",)


@pytest.mark.parametrize(
    "leader, message",
    [
        ("nope", r"joint 'b' mimics joint 'nope', which is not in the chain \(a, b, c\)"),
        ("c", r"joint 'b' mimics 'c', which itself mimics 'a'; chained mimic joints are not supported"),
        ("b", r"joint 'b' mimics itself"),
    ],
)
def test_yaml_mimic_errors_name_both_joints(tmp_path, leader, message):
    import yaml

    row = {"type": "revolute", "theta": 0, "d": 0.1, "a": 0.2, "alpha": 0, "limits": [-1, 1]}
    doc = {
        "name": "y",
        "joints": [
            {"name": "a", **row},
            {"name": "b", **row, "mimic": {"joint": leader, "multiplier": 2}},
            {"name": "c", **row, "mimic": {"joint": "a"}},
        ],
    }
    (tmp_path / "y.yaml").write_text(yaml.safe_dump(doc))
    with pytest.raises(ModelError, match=message):
        load_model(tmp_path / "y.yaml")


def test_as_built_mimic_multiplier_is_a_ratio_not_an_angle(tmp_path):
    """``units: {angle: deg}`` converts angles in ``as_built``; a revolute-revolute multiplier stays as written."""
    from robotcal.io import load_as_built

    (tmp_path / "m.yaml").write_text("""name: m
units: {length: m, angle: deg}
joints:
  - {name: j1, theta: 0, d: 0.3, a: 0, alpha: 0, limits: [-170, 170]}
  - {name: j2, theta: 0, d: 0, a: 0.4, alpha: 90, limits: [-170, 170]}
  - {name: j3, theta: 0, d: 0, a: 0.3, alpha: 0, limits: [-170, 170], mimic: {joint: j2, multiplier: -1}}
as_built:
  mimic3: -1.002
  theta1: 0.1
""")
    truth = load_as_built(tmp_path / "m.yaml")
    assert truth.joints[2].mimic.multiplier == pytest.approx(-1.002, abs=1e-12)
    assert truth.joints[0].theta == pytest.approx(np.radians(0.1), abs=1e-12)

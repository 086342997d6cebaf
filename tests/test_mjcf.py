"""MJCF in and out."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import perturbed, random_model
from robotcal import forward_kinematics, load_builtin
from robotcal.core import ModelError, RobotcalWarning, axis_angle_matrix, xyz_rpy_to_matrix
from robotcal.io import mjcf_xml, read_mjcf
from robotcal.simulation import Simulator

HAND = """<mujoco model="t">
  <compiler angle="degree"/>
  <asset><mesh name="m1" file="missing.stl"/></asset>
  <worldbody>
    <body name="b0" pos="0 0 0.1">
      <body name="b1" pos="0 0 0.2" euler="0 0 30">
        <joint name="j1" type="hinge" axis="0 0 1" range="-90 90" ref="10"/>
        <geom type="mesh" mesh="m1"/>
        <body name="b2" pos="0.3 0 0">
          <joint name="j2" type="slide" axis="1 0 0" pos="0 0 0.01" range="-0.1 0.1"/>
          <geom type="capsule" size="0.02 0.1"/>
          <site name="tip" pos="0.1 0 0"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def test_mjcf_with_missing_mesh_loads_with_its_kinematics(tmp_path):
    p = tmp_path / "t.xml"
    p.write_text(HAND)
    model = read_mjcf(p, tip_site="tip")
    assert model.joint_names == ("j1", "j2")
    np.testing.assert_allclose(model.joints[0].limits, np.radians([-90, 90]))
    q = np.array([[0.3, 0.05], [-0.7, -0.02]])
    for qk, T in zip(q, forward_kinematics(model, q)):
        R = np.eye(4)
        R[:3, :3] = axis_angle_matrix([0, 0, 1], qk[0] - np.radians(10))
        expected = (
            xyz_rpy_to_matrix([0, 0, 0.3], [0, 0, np.radians(30)])
            @ R
            @ xyz_rpy_to_matrix([0.3 + qk[1], 0, 0], [0, 0, 0])
            @ xyz_rpy_to_matrix([0.1, 0, 0], [0, 0, 0])
        )
        np.testing.assert_allclose(T, expected, atol=1e-12)


@pytest.mark.parametrize("kind", ["mdh", "dh", "urdf", "panda"])
def test_exported_mjcf_round_trips_and_simulates(tmp_path, kind):
    rng = np.random.default_rng(6)
    model = perturbed(load_builtin("franka-panda"), rng) if kind == "panda" else random_model(rng, 5, kind, (1,))
    p = tmp_path / "m.xml"
    p.write_text(mjcf_xml(model))
    back = read_mjcf(p, tip_site="tool")
    q = rng.uniform(model.joint_limits[:, 0], model.joint_limits[:, 1], (300, model.n_joints))
    T, Tb = forward_kinematics(model, q), forward_kinematics(back, q)
    assert np.abs(T - Tb).max() < 1e-9
    # the loaded MJCF is usable as the simulated robot
    tool, _ = Simulator(back).frames_at(q[:20])
    assert np.abs(tool - T[:20]).max() < 1e-9
    np.testing.assert_allclose(
        [j.inertial.mass for j in back.joints], [j.inertial.mass for j in model.joints], rtol=1e-9
    )


def test_bad_mjcf(tmp_path):
    p = tmp_path / "x.xml"
    p.write_text('<?xml version="1.0"?><!DOCTYPE m [<!ENTITY e SYSTEM "file:///etc/passwd">]><mujoco model="&e;"/>')
    with pytest.raises(ModelError, match="refused unsafe XML"):
        read_mjcf(p)
    p.write_text('<mujoco><worldbody><body name="b"><joint type="ball"/><geom size="0.1"/></body></worldbody></mujoco>')
    with pytest.raises(ModelError, match="only hinge and slide"):
        read_mjcf(p)
    p.write_text(
        "<mujoco><worldbody><body name='b'><geom size='0.1'/></body><body name='c'><geom size='0.1'/></body></worldbody></mujoco>"
    )
    with pytest.raises(ModelError, match="no hinge or slide joint"):  # two bodies, no joint: no chain
        read_mjcf(p)
    p.write_text("<mujoco><worldbody><body name='b' pos='a b c'/></worldbody></mujoco>")
    with pytest.raises(ModelError, match="MuJoCo cannot read it"):
        read_mjcf(p)


def test_exported_mjcf_reloads_with_its_tool_frame_without_options(tmp_path):
    """robotcal's MJCF names its tool site ``tool``; reading it back needs no tip_site=."""
    import warnings
    from dataclasses import replace

    from conftest import perturbed
    from robotcal.core import xyz_rpy_to_matrix
    from robotcal.io import mjcf_xml, read_mjcf

    model = perturbed(load_builtin("kuka-iiwa14"), np.random.default_rng(3))
    model = replace(model, tool=np.array(model.tool) @ xyz_rpy_to_matrix([0.02, -0.01, 0.2], [0.1, 0.2, 0.3]))
    (tmp_path / "cal.xml").write_text(mjcf_xml(model))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no warning: the tool site is found
        back = read_mjcf(tmp_path / "cal.xml")
    from robotcal.design import candidate_poses

    q = candidate_poses(model, 50, seed=4)
    assert np.abs(forward_kinematics(back, q) - forward_kinematics(model, q)).max() < 1e-9


def test_a_loop_closure_through_the_chain_is_ignored_with_a_warning(tmp_path):
    """A gripper's connect constraint closes a loop that a serial chain cannot hold: say so."""
    (tmp_path / "loop.xml").write_text("""<mujoco>
  <worldbody>
    <body name="a"><joint name="j1" axis="0 0 1"/><geom size="0.05" mass="1"/>
      <body name="b" pos="0 0 0.3"><joint name="j2" axis="0 1 0"/><geom size="0.05" mass="1"/>
        <body name="c" pos="0.3 0 0"><joint name="j3" axis="0 1 0"/><geom size="0.05" mass="1"/></body>
      </body>
      <body name="side" pos="0 0.1 0.3"><joint name="js" axis="0 1 0"/><geom size="0.05" mass="1"/></body>
    </body>
  </worldbody>
  <equality><connect body1="c" body2="side" anchor="0 0 0"/></equality>
</mujoco>""")
    with pytest.warns(RobotcalWarning, match="close a loop"):
        model = read_mjcf(tmp_path / "loop.xml", tip_body="c")
    assert model.n_joints == 3

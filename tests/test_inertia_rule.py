"""One rule for invalid mass properties and one for gripper chains, in every reader (YAML, URDF, MJCF)."""

from __future__ import annotations

import numpy as np
import pytest

from robotcal.core import ModelError, RobotcalWarning
from robotcal.io import checked_inertia, load_model, read_mjcf, read_urdf
from robotcal.io._xml import follower_tail, gripper_named
from robotcal.model import repair_inertia

BAD = (0.01, 0.01, 0.05, 0.0, 0.0, 0.0)  # principal moments violate the triangle inequality (0.01 + 0.01 < 0.05)

YAML = """name: r
units: {{length: m, angle: rad}}
convention: urdf
joints:
  - {{name: j1, theta: 0, d: 0, a: 0, alpha: 0, limits: [-1, 1], axis: [0, 0, 1],
     origin: {{xyz: [0, 0, 0], rpy: [0, 0, 0]}},
     inertial: {{mass: 2.0, com: [0, 0, 0.1], inertia: [{i}]}}}}
"""
URDF = """<robot name="r"><link name="base"/>
  <link name="arm"><inertial><origin xyz="0 0 0.1"/><mass value="2.0"/>
    <inertia ixx="{0}" iyy="{1}" izz="{2}" ixy="{3}" ixz="{4}" iyz="{5}"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1"/></joint></robot>"""
MJCF = """<mujoco><worldbody><body name="arm"><joint name="j1" axis="0 0 1" range="-1 1"/>
  <inertial pos="0 0 0.1" mass="2.0" fullinertia="{0} {1} {2} {3} {4} {5}"/></body></worldbody></mujoco>"""


def _read(kind: str, tmp_path, repair: bool, kinematic: bool = False):
    if kind == "yaml":
        p = tmp_path / "r.yaml"
        p.write_text(YAML.format(i=", ".join(map(str, BAD))))
        return load_model(p, repair_inertia=repair, kinematic=kinematic)
    p = tmp_path / ("r.urdf" if kind == "urdf" else "r.xml")
    p.write_text((URDF if kind == "urdf" else MJCF).format(*BAD))
    reader = read_urdf if kind == "urdf" else read_mjcf
    return reader(p, repair_inertia=repair, kinematic=kinematic)


@pytest.mark.parametrize(
    "kind, where", [("yaml", r"joints\[1\]"), ("urdf", "link 'arm'"), ("mjcf", "body 'arm'")], ids=str
)
def test_every_reader_refuses_or_repairs_an_invalid_inertia_the_same_way(kind, where, tmp_path):
    with pytest.raises(ModelError, match=rf"{where}.*repair_inertia=True") as e:
        _read(kind, tmp_path, False)
    assert "\n" not in str(e.value)
    assert e.value.__context__ is None or e.value.__suppress_context__  # no chained MuJoCo error
    with pytest.warns(RobotcalWarning, match=where):
        model = _read(kind, tmp_path, True)
    inertial = model.joints[0].inertial
    mass, expected = repair_inertia(2.0, BAD)
    assert inertial.mass == mass and inertial.com == pytest.approx((0.0, 0.0, 0.1), abs=1e-15)
    # the same rule everywhere: both small moments raised by half the deficit 0.03 plus 0.1 % of 0.05
    np.testing.assert_allclose(inertial.inertia, expected, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(expected[:3], [0.025025, 0.025025, 0.05], rtol=1e-12)


def test_checked_inertia_keeps_refuses_repairs_or_drops():
    def refuse(problem):
        return ModelError(f"bad: {problem}")

    def warning(problem, ok):
        return f"{problem}: {'repaired' if ok else 'massless'}"

    good = (0.02, 0.03, 0.025, 0.001, -0.002, 0.0005)
    assert checked_inertia(1.5, good, repair="refuse", refuse=refuse, warning=warning) == (1.5, good)
    with pytest.raises(ModelError, match="bad: principal moments .* violate the triangle inequality"):
        checked_inertia(1.5, BAD, repair="refuse", refuse=refuse, warning=warning)
    with pytest.warns(RobotcalWarning, match="mass -1 kg is negative: massless"):
        assert checked_inertia(-1.0, good, repair="repair", refuse=refuse, warning=warning) is None
    with pytest.warns(RobotcalWarning, match="MuJoCo says so: repaired"):  # a problem the caller found
        assert checked_inertia(1.5, good, repair="repair", refuse=refuse, warning=warning, problem="MuJoCo says so")
    with pytest.warns(RobotcalWarning, match="violate the triangle inequality.*: massless"):  # left out: ok is None
        assert checked_inertia(1.5, BAD, repair="keep", refuse=refuse, warning=warning) is None


@pytest.mark.parametrize(
    "kind, where", [("yaml", r"joints\[1\]"), ("urdf", "link 'arm'"), ("mjcf", "body 'arm'")], ids=str
)
def test_a_kinematic_reader_leaves_an_invalid_inertia_out_with_a_warning(kind, where, tmp_path):
    with pytest.warns(RobotcalWarning, match=rf"{where}.*(triangle inequality|A \+ B >= C).*left out") as rec:
        model = _read(kind, tmp_path, False, kinematic=True)
    assert len([w for w in rec if issubclass(w.category, RobotcalWarning)]) == 1
    assert "repair_inertia=True" in str(rec[0].message)  # what a simulation of it needs
    assert model.joints[0].inertial is None  # a model holds no invalid mass properties
    np.testing.assert_allclose(model.joints[0].axis, [0.0, 0.0, 1.0])  # the kinematics are read as usual
    with pytest.raises(ModelError, match="repair_inertia=True"):  # the default still refuses
        _read(kind, tmp_path, False)


@pytest.mark.parametrize(
    "followers, tail", [([False, False], 0), ([False, True], 1), ([False, True, True], 2), ([True, False], 0)]
)
def test_follower_tail_counts_the_coupled_joints_at_the_end(followers, tail):
    assert follower_tail(followers) == tail


def test_gripper_names_only_inform():
    assert gripper_named("hand_joint Left_FINGER") and gripper_named("jaw_1 b")
    assert not gripper_named("wrist_3_joint wrist_3_link")

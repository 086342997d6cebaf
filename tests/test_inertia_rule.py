"""One rule for invalid mass properties and one for gripper chains, in every reader (YAML, URDF, MJCF)."""

from __future__ import annotations

import numpy as np
import pytest

from robotcal.core._errors import ModelError, RobotcalWarning
from robotcal.io._inertia import checked_inertia
from robotcal.io._mjcf import read_mjcf
from robotcal.io._urdf import read_urdf
from robotcal.io._xml import gripper_tail
from robotcal.io._yaml import load_model
from robotcal.model._robot import repair_inertia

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


def _read(kind: str, tmp_path, repair: bool):
    if kind == "yaml":
        p = tmp_path / "r.yaml"
        p.write_text(YAML.format(i=", ".join(map(str, BAD))))
        return load_model(p, repair_inertia=repair)
    p = tmp_path / ("r.urdf" if kind == "urdf" else "r.xml")
    p.write_text((URDF if kind == "urdf" else MJCF).format(*BAD))
    return read_urdf(p, repair_inertia=repair) if kind == "urdf" else read_mjcf(p, repair_inertia=repair)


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
    assert checked_inertia(1.5, good, repair=False, refuse=refuse, warning=warning) == (1.5, good)
    with pytest.raises(ModelError, match="bad: principal moments .* violate the triangle inequality"):
        checked_inertia(1.5, BAD, repair=False, refuse=refuse, warning=warning)
    with pytest.warns(RobotcalWarning, match="mass -1 kg is negative: massless"):
        assert checked_inertia(-1.0, good, repair=True, refuse=refuse, warning=warning) is None
    with pytest.warns(RobotcalWarning, match="MuJoCo says so: repaired"):  # a problem the caller found
        assert checked_inertia(1.5, good, repair=True, refuse=refuse, warning=warning, problem="MuJoCo says so")


@pytest.mark.parametrize(
    "joints, tail",
    [
        ([("j1 l1", False), ("j2 l2", False)], 0),
        ([("j1 l1", False), ("hand_joint Left_FINGER", False)], 1),  # a gripper word in the link, any case
        ([("j1 l1", False), ("j2 l2", True), ("Jaw b", False)], 2),  # a follower, then a jaw
        ([("claw1 a", False), ("knuckle b", False)], 2),  # all of them (the caller keeps such a chain)
        ([("gripper_base g", False), ("j2 l2", False)], 0),  # only the end counts
    ],
)
def test_gripper_tail_counts_the_gripper_joints_at_the_end(joints, tail):
    assert gripper_tail(joints) == tail

"""Compensation (robotcal.design.compensate) and the controller that holds a pose (robotcal.simulation.hold)."""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest

pytest.importorskip("mujoco")

from robotcal.core import DataError  # noqa: E402
from robotcal.design import compensate, error_stats  # noqa: E402
from robotcal.io import ServoSettings, load_builtin  # noqa: E402
from robotcal.kinematics import forward_kinematics  # noqa: E402
from robotcal.simulation import Simulator, as_built_truth, hold  # noqa: E402


@pytest.fixture(scope="module")
def arm():
    nominal = load_builtin("paper-arm")
    return nominal, as_built_truth(nominal, errors=(1e-3, 1e-3), seed=3)


def _q(model, count, seed):
    lim = model.joint_limits
    return np.random.default_rng(seed).uniform(0.8 * lim[:, 0], 0.8 * lim[:, 1], (count, model.n_joints))


def test_the_plain_servo_sags_and_the_integral_term_holds_the_command(arm):
    _, truth = arm
    sim = Simulator(truth, servo=ServoSettings(gravity_compensation=False))
    q = _q(truth, 4, seed=1)
    plain = hold(sim, q, integral=False)
    assert np.abs(plain.joint_error).max() > 1e-3  # milliradians of sag under gravity
    held = hold(sim, q)
    assert np.abs(held.joint_error).max() <= 1e-9
    assert held.corrections.min() >= 1  # the integral term did the work
    exact = forward_kinematics(truth, q)[:, :3, 3]  # where the arm is at exactly the command
    assert np.linalg.norm(held.position - exact, axis=1).max() < 1e-9
    assert np.linalg.norm(plain.position - exact, axis=1).min() > 1e-4
    doc = held.to_dict()
    assert doc["controller"] == "position servo with integral term" and doc["max_joint_error"] <= 1e-9


def test_gravity_compensation_holds_without_corrections(arm):
    _, truth = arm
    held = hold(Simulator(truth, servo=ServoSettings(gravity_compensation=True)), _q(truth, 4, seed=2))
    assert np.abs(held.joint_error).max() <= 1e-9
    assert held.corrections.max() == 0


@pytest.mark.slow
def test_compensated_commands_reach_the_targets_on_the_as_built_arm(arm):
    nominal, truth = arm
    targets = forward_kinematics(truth, _q(truth, 20, seed=4))[:, :3, 3]
    targets[5] = [1.5, 0.0, 0.0]  # beyond the arm's reach of 0.63 m
    c = compensate(truth, targets, nominal=nominal, truth=truth)  # the calibration is perfect: the truth itself
    assert c.compensated.status[5] == "unreachable" and c.nominal.status[5] == "unreachable"
    v = c.verification
    assert v is not None and 5 not in v.compared.tolist()
    assert len(v.compared) == int(c.usable.sum()) >= 17  # every other target both models reach is compared
    assert v.compensated_error.max() < 1e-8  # IK to 1e-9 m, the controller's hold to 1e-9 rad
    assert v.nominal_error.mean() > 1e-3  # millimetres of as-built error without compensation
    doc = c.to_dict()
    assert doc["verification"]["compensated_mm"]["count"] == len(v.compared)
    assert doc["verification"]["steady_state"]["max_joint_error"] <= 1e-9
    assert doc["status"][5] == "unreachable"


@pytest.mark.slow
def test_the_correction_table_is_compensated_minus_nominal(arm):
    nominal, truth = arm
    q = _q(truth, 6, seed=5)
    targets = forward_kinematics(truth, q)[:, :3, 3]
    targets[2] = [0.0, 0.0, 2.0]
    c = compensate(truth, targets, nominal=nominal)
    assert c.verification is None
    rows = list(csv.reader(io.StringIO(c.correction_csv("deg"))))
    assert rows[0] == ["# units: angle=deg length=m"]
    assert rows[1][:2] == ["target", "status"] and rows[1][2] == "shoulder_1_offset"
    table = rows[2:]
    assert [r[0] for r in table] == ["1", "2", "3", "4", "5", "6"]
    assert table[2][1] == "unreachable" and table[2][2:] == [""] * 7  # no offsets for a target not reached
    for k in (0, 1, 3, 4, 5):
        offsets = np.radians([float(v) for v in table[k][2:]])
        np.testing.assert_allclose(offsets, c.compensated.q[k] - c.nominal.q[k], atol=1e-12)
        # the nominal command plus the offset is the compensated command: the truth reaches the target
        p = forward_kinematics(truth, c.nominal.q[k] + offsets)[:3, 3]
        assert np.linalg.norm(p - targets[k]) < 1e-9
    commands = list(csv.reader(io.StringIO(c.commands_csv())))
    assert commands[1][-1] == "model_error_mm" and commands[4][1] == "unreachable"
    assert float(commands[4][-1]) > 1000  # the nearest point is more than a metre away, and said so


def test_error_statistics_and_bad_input():
    s = error_stats([1e-3, 2e-3, 3e-3, 4e-3])
    assert s["mean_mm"] == pytest.approx(2.5) and s["max_mm"] == pytest.approx(4.0)
    assert s["rms_mm"] == pytest.approx(np.sqrt(7.5)) and s["p95_mm"] == pytest.approx(3.85)
    nominal = load_builtin("paper-arm")
    with pytest.raises(DataError, match="nominal= model 'ur5e' has joints"):
        compensate(nominal, [[0.1, 0.1, -0.3]], nominal=load_builtin("ur5e"))


@pytest.mark.slow
def test_pose_targets_seen_from_a_device_frame(arm):
    """Targets in a measuring device's frame: the calibrated model's base holds the device's pose, and the
    verification takes the simulator's world points into that frame (``device=``)."""
    from dataclasses import replace

    from robotcal.core import xyz_rpy_to_matrix

    nominal, truth = arm
    D = xyz_rpy_to_matrix([0.8, -0.3, 0.2], [0.1, -0.2, 0.7])  # the device's pose in the world
    seen = replace(truth, base=np.linalg.inv(D) @ truth.base)  # the truth as the device sees it
    targets = forward_kinematics(seen, _q(truth, 8, seed=6))  # poses (8, 4, 4), in the device frame
    before = replace(nominal, base=seen.base)
    c = compensate(seen, targets, nominal=before, truth=truth, device=D)
    assert c.compensated.status == ("reached",) * 8
    assert c.compensated.orientation_error is not None and c.compensated.orientation_error.max() <= 1e-9
    v = c.verification
    assert v is not None and v.compensated_error.max() < 1e-8 and v.nominal_error.mean() > 1e-3
    wrong = compensate(seen, targets, nominal=before, truth=truth)  # the device frame left out: metres off
    assert wrong.verification is not None and wrong.verification.compensated_error.min() > 0.1
    with pytest.raises(DataError, match=r"device= must be a finite 4x4 transform"):
        compensate(seen, targets[:1], nominal=before, truth=truth, device=np.eye(3))


def test_a_simulator_of_its_own_can_be_the_truth(arm):
    """``truth=`` takes a simulator built elsewhere: here the plain servo, held by the integral term alone."""
    nominal, truth = arm
    targets = forward_kinematics(truth, _q(truth, 4, seed=7))[:, :3, 3]
    sim = Simulator(truth, servo=ServoSettings(gravity_compensation=False))
    c = compensate(truth, targets, nominal=nominal, truth=sim)
    v = c.verification
    assert v is not None and v.steady_state["controller"] == "PD servo and integral term"
    assert v.steady_state["max_joint_error"] <= 1e-9 and v.compensated_error.max() < 1e-8

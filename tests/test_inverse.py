"""Inverse kinematics (robotcal.kinematics.inverse_kinematics): convergence to 1e-9 m on the model, statuses."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from robotcal.core import DataError
from robotcal.io import load_builtin
from robotcal.kinematics import REACHED_TOL, forward_kinematics, inverse_kinematics
from robotcal.model import Family, Joint, Param, RobotModel, register_family


def _random_q(model: RobotModel, count: int, seed: int) -> np.ndarray:
    lim = model.joint_limits
    return np.random.default_rng(seed).uniform(0.9 * lim[:, 0], 0.9 * lim[:, 1], (count, model.n_joints))


def _planar(limit: float = 1.0) -> RobotModel:
    """Two revolute joints about z, links 0.5 m and 0.4 m (modified DH: a of row 2, then the tool)."""
    joints = (
        Joint(name="j1", theta=0.0, d=0.0, a=0.0, alpha=0.0, limits=(-limit, limit)),
        Joint(name="j2", theta=0.0, d=0.0, a=0.5, alpha=0.0, limits=(-limit, limit), hayati=False),
    )
    tool = np.eye(4)
    tool[0, 3] = 0.4
    return RobotModel("planar", joints, tool=tool)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["paper-arm", "ur5e", "kuka-iiwa14"])
def test_random_reachable_positions_converge_to_1e_9(name):
    model = load_builtin(name)
    q = _random_q(model, 60, seed=1)
    target = forward_kinematics(model, q)[:, :3, 3]
    sol = inverse_kinematics(model, target)
    assert sol.status == ("reached",) * 60
    achieved = forward_kinematics(model, sol.q)[:, :3, 3]  # checked independently of the solver's own errors
    assert np.linalg.norm(achieved - target, axis=1).max() <= REACHED_TOL
    lim = model.joint_limits
    assert np.all(sol.q >= lim[:, 0]) and np.all(sol.q <= lim[:, 1])


@pytest.mark.slow
@pytest.mark.parametrize("name", ["paper-arm", "ur5e"])
def test_random_reachable_poses_converge_in_position_and_orientation(name):
    model = load_builtin(name)
    T = forward_kinematics(model, _random_q(model, 40, seed=2))
    sol = inverse_kinematics(model, T)
    assert sol.status == ("reached",) * 40
    A = forward_kinematics(model, sol.q)
    assert np.linalg.norm(A[:, :3, 3] - T[:, :3, 3], axis=1).max() <= REACHED_TOL
    dR = np.einsum("nij,nkj->nik", A[:, :3, :3], T[:, :3, :3])  # A R_T^T: identity to 1e-9 rad
    assert np.abs(dR - np.eye(3)).max() < 2e-9
    assert sol.orientation_error is not None and sol.orientation_error.max() <= REACHED_TOL


@pytest.mark.slow
def test_targets_beyond_reach_are_unreachable_and_the_rest_still_solved():
    model = load_builtin("paper-arm")
    target = forward_kinematics(model, _random_q(model, 10, seed=3))[:, :3, 3]
    target[[2, 7]] = [[2.0, 0.0, 0.0], [0.0, -1.5, 0.3]]  # the arm reaches 0.63 m
    sol = inverse_kinematics(model, target)
    assert sol.status[2] == sol.status[7] == "unreachable"
    assert sol.position_error[2] > 1.3 and sol.position_error[7] > 0.8  # the nearest point is far, and said so
    others = [k for k in range(10) if k not in (2, 7)]
    assert all(sol.status[k] == "reached" for k in others)
    assert sol.position_error[others].max() <= REACHED_TOL
    assert sol.counts() == {"reached": 8, "within_tolerance": 0, "limit_bound": 0, "unreachable": 2}


def test_targets_beyond_the_limits_are_limit_bound():
    model = _planar(limit=1.0)
    q = np.array([[1.4, 0.5], [0.3, -0.4], [-0.2, 1.3]])  # rows 0 and 2 need a joint beyond 1 rad
    target = forward_kinematics(model, q)[:, :3, 3]
    sol = inverse_kinematics(model, target)
    assert sol.status == ("limit_bound", "reached", "limit_bound")
    assert np.all(np.abs(sol.q) <= 1.0)  # never beyond the limits
    assert sol.position_error[[0, 2]].min() > 1e-3
    assert np.linalg.norm(forward_kinematics(model, sol.q[1])[:3, 3] - target[1]) <= REACHED_TOL
    free = inverse_kinematics(_planar(limit=math.pi), target)  # the same targets, the limits widened: reached
    assert free.status == ("reached",) * 3


def test_a_tolerance_between_reached_and_not():
    model = _planar(limit=math.pi)
    target = forward_kinematics(model, np.array([[0.3, 0.7]]))[:, :3, 3]
    target[0, 2] = 1e-5  # 10 um out of the arm's plane: no joint moves the tool there
    assert inverse_kinematics(model, target).status == ("unreachable",)
    sol = inverse_kinematics(model, target, tolerance=2e-5)
    assert sol.status == ("within_tolerance",)
    assert sol.position_error[0] == pytest.approx(1e-5, rel=1e-6)


def test_every_family_of_the_model_is_in_the_solution():
    """An encoder gain (a family that maps readings to joint values) changes the commands it needs."""
    model = load_builtin("ur5e")  # six joints and pose targets: the solution near the seed is unique
    q = _random_q(model, 5, seed=4)
    target = forward_kinematics(model, q)
    gained = model.with_parameters({"gain1": 0.02})
    sol = inverse_kinematics(gained, target, seed=q)
    assert sol.status == ("reached",) * 5
    np.testing.assert_allclose(forward_kinematics(gained, sol.q)[:, :3, 3], target[:, :3, 3], atol=REACHED_TOL)
    np.testing.assert_allclose(sol.q[:, 0], q[:, 0] / 1.02, atol=1e-6)  # joint 1's reading is its value / (1 + k)
    np.testing.assert_allclose(sol.q[:, 1:], q[:, 1:], atol=1e-6)  # 1e-9 m and rad, near a singular pose


def test_bad_targets_and_seeds_are_named():
    model = load_builtin("paper-arm")
    with pytest.raises(DataError, match=r"targets=.*\(N, 3\).*shape \(4, 2\)"):
        inverse_kinematics(model, np.zeros((4, 2)))
    with pytest.raises(DataError, match=r"targets= has non-finite values in row\(s\) \[1\]"):
        inverse_kinematics(model, [[0.1, 0.2, 0.3], [np.nan, 0, 0]])
    bad = np.tile(np.eye(4), (2, 1, 1))
    bad[1, 0, 0] = 2.0
    with pytest.raises(DataError, match=r"row\(s\) \[1\]: the rotation is not a proper rotation"):
        inverse_kinematics(model, bad)
    with pytest.raises(DataError, match=r"seed= row 0: joint 'elbow' = 3 is beyond its limits"):
        inverse_kinematics(model, [[0.1, 0.2, -0.3]], seed=[0, 0, 0, 3.0, 0, 0, 0])
    with pytest.raises(DataError, match=r"seed= must be finite joint values, shape \(7,\)"):
        inverse_kinematics(model, [[0.1, 0.2, -0.3]], seed=[0, 0])
    with pytest.raises(DataError, match="tolerance= must be"):
        inverse_kinematics(model, [[0.1, 0.2, -0.3]], tolerance=0.0)


@register_family
@dataclass(frozen=True)
class _Sag(Family):
    """A joint-value offset that depends on the pose, as a compliance c_i tau_i(q) does: ``c_i cos(q_i)``."""

    kind = "ik_test_sag"
    patterns = ("sag{i}",)

    def params(self, model):
        return tuple(
            Param(name=f"sag{i + 1}", unit="rad", scale=1e-3, nominal=self.value(f"sag{i + 1}"), joint=i, field="c")
            for i, j in enumerate(model.joints)
            if j.mimic is None
        )

    def joint_map(self, q, phi):
        return None, phi * np.cos(q)

    def joint_partials(self, q, phi):
        return np.arange(q.shape[1]), np.cos(q)

    def joint_rate(self, q, phi):
        return -phi * np.sin(q)


def test_a_pose_dependent_family_is_compensated():
    """A plug-in family whose joint offset depends on q (like a compliance) is in the solution: targets
    of the model with it are reached to 1e-9 m, and the commands differ from the plain model's."""
    plain = load_builtin("ur5e")
    sag = {f"sag{i + 1}": c for i, c in enumerate([4e-3, -3e-3, 5e-3, 2e-3, -4e-3, 3e-3])}
    model = plain.with_family(_Sag()).with_parameters(sag)
    q = _random_q(plain, 20, seed=6)
    target = forward_kinematics(model, q)
    sol = inverse_kinematics(model, target, seed=q)
    assert sol.status == ("reached",) * 20
    np.testing.assert_allclose(sol.q, q, atol=1e-6)  # the readings that gave the targets, through the family
    naive = inverse_kinematics(plain, target, seed=q)  # the same targets without the family
    miss = np.linalg.norm(forward_kinematics(model, naive.q)[:, :3, 3] - target[:, :3, 3], axis=1)
    assert miss.min() > 1e-4  # a tenth of a millimetre and more: what ignoring the family would cost


def test_a_path_is_solved_continuously():
    """Along a straight line of poses, each target starts from the previous one: the joints move smoothly."""
    model = load_builtin("ur5e")
    q0 = np.array([0.3, -1.2, 1.4, -1.5, -1.6, 0.2])
    a, b = forward_kinematics(model, q0), forward_kinematics(model, q0 + [0.4, 0.3, -0.3, 0.2, 0.3, 0.5])
    s = np.linspace(0.0, 1.0, 60)[:, None]
    line = np.tile(a, (60, 1, 1))
    line[:, :3, 3] = (1 - s) * a[:3, 3] + s * b[:3, 3]  # the orientation of the start, the position along a line
    sol = inverse_kinematics(model, line, q0, path=True)
    assert sol.status == ("reached",) * 60
    assert np.abs(np.diff(sol.q, axis=0)).max() < 0.1  # no jump between branches
    np.testing.assert_allclose(sol.q[0], q0, atol=1e-6)
    jumps = inverse_kinematics(model, line)  # from the zero pose each: reached too, on any branch
    assert jumps.status == ("reached",) * 60

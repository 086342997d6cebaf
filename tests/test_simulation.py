"""MuJoCo against our kinematics, and the measurement step's contract."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import robotcal
from conftest import random_model
from robotcal import forward_kinematics, link_frames, load_builtin_as_built
from robotcal.core import DataError, SimulationError, rotation_angle
from robotcal.io import ServoSettings
from robotcal.simulation import Simulator, SineTrajectory


def _q(model, rng, N):
    lim = model.joint_limits
    return rng.uniform(lim[:, 0], lim[:, 1], size=(N, model.n_joints))


@pytest.mark.parametrize(
    "convention,prismatic,parallel",
    [
        ("mdh", (), ()),
        ("dh", (), ()),
        ("mdh", (2,), ()),
        ("dh", (1, 4), ()),
        ("mdh", (), (2, 3)),
        ("dh", (0,), (1, 2)),
        ("urdf", (), ()),
        ("urdf", (1, 3), ()),
    ],
)
def test_mujoco_frames_equal_forward_kinematics(convention, prismatic, parallel):
    """1000 random configurations: tool site and every link frame to 1e-12 m and 1e-12 rad."""
    rng = np.random.default_rng(2024)
    model = random_model(rng, 6, convention, prismatic, parallel)
    if convention != "urdf":
        assert all(abs(j.a) > 0 and abs(j.alpha) > 0 and abs(j.theta) > 0 for j in model.joints)
    sim = Simulator(model)
    q = _q(model, rng, 1000)
    tool, links = sim.frames_at(q)
    T, L = forward_kinematics(model, q), link_frames(model, q)
    assert np.abs(tool[:, :3, 3] - T[:, :3, 3]).max() < 1e-12
    assert rotation_angle(np.swapaxes(tool[:, :3, :3], 1, 2) @ T[:, :3, :3]).max() < 1e-12
    assert np.abs(links[..., :3, 3] - L[..., :3, 3]).max() < 1e-12
    assert rotation_angle(np.swapaxes(links[..., :3, :3], -1, -2) @ L[..., :3, :3]).max() < 1e-12


def test_paper_arm_frames_equal_forward_kinematics():
    model = load_builtin_as_built("paper-arm")
    rng = np.random.default_rng(5)
    q = _q(model, rng, 1000)
    tool, links = Simulator(model).frames_at(q)
    assert np.abs(tool - forward_kinematics(model, q)).max() < 1e-12
    assert np.abs(links - link_frames(model, q)).max() < 1e-12


def test_masses_reach_the_simulator():
    model = load_builtin_as_built("paper-arm")
    sim = Simulator(model)
    np.testing.assert_allclose(sim.mj_model.body_mass[2:], [j.inertial.mass for j in model.joints])
    assert sim.mj_model.opt.timestep <= 1e-3
    assert sim.mj_model.opt.gravity[2] == pytest.approx(-9.81)


@pytest.fixture(scope="module")
def paper_run():
    model = load_builtin_as_built("paper-arm")
    return model, Simulator(model).run(SineTrajectory.paper(7), 10.0, 0.1)


def test_trajectory_records_state_not_commands(paper_run):
    model, meas = paper_run
    assert len(meas) == 101
    np.testing.assert_allclose(meas.time, np.arange(101) * 0.1, atol=1e-12)
    np.testing.assert_allclose(meas.command, np.sin(meas.time)[:, None] * np.ones(7), atol=1e-12)
    err = meas.tracking_error()
    # servos lag under gravity and inertia: the state is not the command...
    assert np.abs(err).max() > 1e-3
    # ...but follows it (the arm is controlled, not falling)
    assert np.abs(err).max() < 0.1
    # starts at rest, hanging down at the command for t = 0
    np.testing.assert_allclose(meas.q[0], 0.0, atol=1e-12)
    # positions belong to the recorded state (kinematics recomputed before each sample)
    np.testing.assert_allclose(meas.position, forward_kinematics(model, meas.q)[:, :3, 3], atol=1e-12, rtol=0)


def test_simulation_is_deterministic(paper_run):
    model, meas = paper_run
    again = Simulator(model).run(SineTrajectory.paper(7), 10.0, 0.1)
    np.testing.assert_array_equal(again.q, meas.q)
    np.testing.assert_array_equal(again.position, meas.position)


def test_noise_is_seeded_and_added_after(paper_run):
    _, meas = paper_run
    a = meas.with_noise(1e-4, 1e-5, seed=42)
    b = meas.with_noise(1e-4, 1e-5, seed=42)
    c = meas.with_noise(1e-4, 1e-5, seed=43)
    np.testing.assert_array_equal(a.position, b.position)
    np.testing.assert_array_equal(a.q, b.q)
    assert not np.array_equal(a.position, c.position)
    dev = a.position - meas.position
    assert 0.8e-4 < dev.std() < 1.2e-4
    assert 0.8e-5 < (a.q - meas.q).std() < 1.2e-5
    assert a.meta["noise"]["seed"] == 42


def test_other_trajectories_and_static_poses():
    model = load_builtin_as_built("paper-arm")
    sim = Simulator(model)
    traj = SineTrajectory(
        amplitude=np.linspace(0.2, 0.8, 7),
        frequency=np.linspace(0.5, 1.5, 7),
        phase=np.linspace(0, 3, 7),
        offset=np.full(7, 0.1),
    )
    meas = sim.run(traj, 2.0, 0.05)
    assert len(meas) == 41
    np.testing.assert_allclose(meas.command, traj(meas.time))
    poses = np.array([[0.3, 0.5, -0.2, 1.0, 0.1, -0.4, 0.2], [-0.5, 0.8, 0.4, 1.4, -0.3, 0.6, -0.1]])
    settled = sim.settle(poses)
    np.testing.assert_array_equal(settled.command, poses)
    # settled, but held off the target by gravity: the recorded state is the truth
    assert 1e-5 < np.abs(settled.q - poses).max() < 0.05
    np.testing.assert_allclose(settled.position, forward_kinematics(model, settled.q)[:, :3, 3], atol=1e-12)


def test_bad_simulation_requests():
    model = load_builtin_as_built("paper-arm")
    with pytest.raises(SimulationError, match="physics step"):
        Simulator(model, timestep=0.01)
    sim = Simulator(model)
    with pytest.raises(DataError, match="7"):
        sim.run(SineTrajectory.paper(6))
    with pytest.raises(DataError, match="multiple"):
        sim.run(SineTrajectory.paper(7), 1.0, 0.00015)
    with pytest.raises(DataError, match="shape"):
        sim.settle(np.zeros((2, 3)))


@pytest.mark.parametrize("name", ["paper-arm", "ur5e", "kuka-iiwa14", "franka-panda"])
def test_built_in_arms_keep_the_fixed_servo(name):
    """Light arms: the bandwidth asks less than kp = 2000 of every joint, so the servos (and the
    demo's figures) are those of a fixed gain, damped as MuJoCo's dampratio does it."""
    model = load_builtin_as_built(name) if name == "paper-arm" else robotcal.load_builtin(name)
    sim = Simulator(model)
    assert np.all(sim.kp == 2000.0) and not sim.gravity_compensation
    assert np.all((2 * np.pi * 2.0) ** 2 * sim.joint_inertia < 2000.0)
    fixed = Simulator(model, servo=ServoSettings(bandwidth=0.0))
    np.testing.assert_array_equal(sim.kv, fixed.kv)
    np.testing.assert_array_equal(sim.mj_model.actuator_biasprm, fixed.mj_model.actuator_biasprm)


def test_gravity_compensation_settles_at_the_command():
    model = load_builtin_as_built("paper-arm")
    poses = np.array([[0.3, 0.5, -0.2, 1.0, 0.1, -0.4, 0.2], [-0.5, 0.8, 0.4, 1.4, -0.3, 0.6, -0.1]])
    plain = Simulator(model).settle(poses)
    held = Simulator(model, servo=ServoSettings(gravity_compensation=True)).settle(poses)
    assert np.abs(plain.q - poses).max() > 1e-3  # the plain servo sags by (gravity torque) / kp
    assert np.abs(held.q - poses).max() < 1e-6
    np.testing.assert_allclose(held.position, forward_kinematics(model, held.q)[:, :3, 3], atol=1e-12)


def test_bandwidth_only_gains():
    """kp = 0: every gain from the bandwidth, (2 pi f)^2 times the joint's largest inertia."""
    model = load_builtin_as_built("paper-arm")
    sim = Simulator(model, servo=ServoSettings(kp=0.0, bandwidth=5.0, gravity_compensation=False))
    np.testing.assert_allclose(sim.kp, (2 * np.pi * 5.0) ** 2 * sim.joint_inertia, rtol=1e-12)
    np.testing.assert_allclose(sim.kv, 2 * np.sqrt(sim.kp * sim.joint_inertia), rtol=1e-12)  # critical at the largest
    # the largest inertia is at least what the zero pose and any sampled pose have
    lim = model.joint_limits
    q = np.random.default_rng(1).uniform(lim[:, 0], lim[:, 1], (30, 7))
    diag = []
    for qk in q:
        sim.mj_data.qpos[:] = qk
        mujoco.mj_forward(sim.mj_model, sim.mj_data)
        M = np.zeros((7, 7))
        mujoco.mj_fullM(sim.mj_model, sim.mj_data, M)
        diag.append(np.diag(M))
    assert np.all(np.max(diag, axis=0) <= sim.joint_inertia * 1.05)
    data = sim.settle(q[:2] * 0.5)
    assert len(data) == 2


@pytest.mark.parametrize(
    "kwargs,pattern",
    [
        (dict(duration=-1.0), r"duration= must be a finite positive number of seconds, got -1"),
        (dict(duration=float("nan")), r"duration= must be a finite positive number of seconds, got nan"),
        (dict(duration=0.0), r"duration= must be a finite positive"),
        (dict(sample_dt=0.0), r"sample_dt= must be a finite positive"),
        (dict(sample_dt=float("inf")), r"sample_dt= must be a finite positive"),
        (dict(duration=1.0, sample_dt=2.0), r"sample_dt= 2 s is longer than duration= 1 s"),
        (dict(duration=1e9), r"duration= 1e\+09 s needs 1e\+12 physics steps .* limit is 1e\+07"),
        (dict(duration="ten"), r"duration= must be a number of seconds, got 'ten'"),
    ],
)
def test_run_refuses_bad_times(kwargs, pattern):
    sim = Simulator(load_builtin_as_built("paper-arm"))
    with pytest.raises(DataError, match=pattern):
        sim.run(SineTrajectory.paper(7), **kwargs)


def test_bad_servo_and_settle_settings():
    model = load_builtin_as_built("paper-arm")
    with pytest.raises(SimulationError, match=r"servo kp= must be a finite non-negative number, got -1"):
        ServoSettings(kp=-1.0)
    with pytest.raises(SimulationError, match=r"servo bandwidth= must be a finite non-negative number, got nan"):
        ServoSettings(bandwidth=float("nan"))
    with pytest.raises(SimulationError, match=r"kp= and bandwidth= are both 0"):
        ServoSettings(kp=0.0, bandwidth=0.0)
    with pytest.raises(DataError, match=r"settle_time= must be a finite positive number of s, got 0"):
        Simulator(model, settle_time=0.0)
    sim = Simulator(model)
    with pytest.raises(DataError, match=r"K >= 1"):
        sim.settle(np.zeros((0, 7)))
    with pytest.raises(DataError, match=r"max_time= must be a finite positive"):
        sim.settle(np.zeros((1, 7)), max_time=float("nan"))

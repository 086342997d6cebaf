"""The simulator's chunked stepping (mujoco.rollout) against a test after every mj_step.

The references below are the simulator's former per-step loops: they step the data once per
``mj_step`` call and test (or sample) after every step. The chunked paths must give their
recordings bit for bit, whatever the chunk sizes, on a plain arm, a mimic arm (its equality
constraint makes MuJoCo's solver use the warm start the chunks carry over) and encoder gains.
"""

from __future__ import annotations

import re

import mujoco
import numpy as np
import pytest

from robotcal import load_builtin, load_builtin_as_built
from robotcal.apps.cli import main
from robotcal.core import SimulationError
from robotcal.io import ServoSettings, read_urdf
from robotcal.simulation import SettleError, Simulator, SineTrajectory, _stepping
from test_mimic import ARM


def _step_run(sim, trajectory, duration, sample_dt):
    """The former Simulator.run: mj_step per step, the state sampled before every ``every``-th step."""
    m, d, dt = sim.mj_model, sim.mj_data, sim.timestep
    every = int(round(sample_dt / dt))
    n_steps = int(round(duration / sample_dt)) * every
    commands = trajectory(np.arange(n_steps + 1) * dt)
    sim._reset(commands[0])
    out = []
    for step in range(n_steps + 1):
        if step % every == 0:
            out.append(sim._sample())
        if step < n_steps:
            d.ctrl[:] = sim._target(commands[step])
            mujoco.mj_step(m, d)
    return [np.array(v) for v in zip(*out)]


def _step_settle(sim, poses, velocity_tol=1e-6, min_time=0.2, max_time=5.0):
    """The former Simulator.settle: mj_step per step, the stopping test after every step."""
    m, d = sim.mj_model, sim.mj_data
    sim._reset(poses[0])
    out, steps = [], []
    for target in poses:
        d.ctrl[:] = sim._target(target)
        t0, n = d.time, 0
        while True:
            mujoco.mj_step(m, d)
            n += 1
            if d.time - t0 >= min_time and np.max(np.abs(d.qvel)) < velocity_tol:
                break
            if d.time - t0 > max_time:
                return [np.array(v) for v in zip(*out)], steps, (d.time, np.abs(d.qvel).max())
        out.append(sim._sample())
        steps.append(n)
    return [np.array(v) for v in zip(*out)], steps, None


def _assert_same(meas, ref):
    q, p, R = ref
    np.testing.assert_array_equal(meas.q, q)  # bit for bit, which is within 1e-12 m and rad
    np.testing.assert_array_equal(meas.position, p)
    np.testing.assert_array_equal(meas.orientation, R)


@pytest.fixture(scope="module")
def paper():
    return Simulator(load_builtin_as_built("paper-arm"))


@pytest.fixture(scope="module")
def mimic(tmp_path_factory):
    p = tmp_path_factory.mktemp("mimic") / "arm.urdf"
    p.write_text(ARM)
    model = read_urdf(p, tip_link="tool0")
    return Simulator(model.with_parameters({"mimic3": -0.503, "theta3": 0.202, "theta2": -1e-3}))


@pytest.mark.parametrize("chunk", [10_000, 130, 1])
def test_trajectory_through_rollout_equals_the_step_loop(paper, monkeypatch, chunk):
    """Chunks of 10,000 steps (one here), of 130 (two samples each, 30 steps left over) and of one sample."""
    monkeypatch.setattr("robotcal.simulation._mujoco.RUN_CHUNK_STEPS", chunk)
    traj = SineTrajectory.heldout(7)
    meas = paper.run(traj, 1.5, 0.05)
    assert len(meas) == 31 and meas.time[-1] == pytest.approx(1.5)
    _assert_same(meas, _step_run(paper, traj, 1.5, 0.05))
    assert np.abs(meas.q - meas.command).max() > 1e-4  # the recorded state lags its command: it is no copy of it


def test_mimic_and_gained_arms_through_rollout_equal_the_step_loop(mimic, monkeypatch):
    monkeypatch.setattr("robotcal.simulation._mujoco.RUN_CHUNK_STEPS", 250)  # four chunks: warm starts carried
    traj = SineTrajectory.heldout(3)
    _assert_same(mimic.run(traj, 1.0, 0.05), _step_run(mimic, traj, 1.0, 0.05))
    q = np.random.default_rng(5).uniform(-1.2, 1.2, (4, 3))
    _assert_same(mimic.settle(q), _step_settle(mimic, q)[0])
    ur = load_builtin("ur5e")
    gained = Simulator(ur.with_parameters(dict(zip(ur.gain_names, [1e-3, -1e-3, 2e-3, 0, 0, 1e-3]))))
    traj = SineTrajectory.paper(6)
    _assert_same(gained.run(traj, 0.5, 0.1), _step_run(gained, traj, 0.5, 0.1))


def test_without_the_warm_start_the_chunks_of_a_mimic_arm_would_differ(mimic):
    """What the test above guards: a chunk started without the solver's warm start is not the step loop."""
    st = _stepping.Stepper(mimic.mj_model, mimic.mj_data)
    mimic._reset(np.array([0.3, -0.4, 0.5]))
    ctrl = np.tile(mimic._target(np.array([0.5, 0.2, -0.3])), (60, 1))
    ref = st.roll(ctrl)[0]  # after this chunk, the data holds the last step's warm start
    again = st.roll(ctrl)[0]
    mimic._reset(np.array([0.3, -0.4, 0.5]))
    st.roll(ctrl)
    mimic.mj_data.qacc_warmstart[:] = 0.0
    cold = st.roll(ctrl)[0]
    assert not np.array_equal(again, cold) and np.abs(again - cold).max() < 1e-6
    assert np.isfinite(ref).all()


@pytest.mark.parametrize("chunk", [50, 1, 7, 1000])
def test_chunked_settle_stops_at_the_step_a_test_after_every_step_stops(paper, monkeypatch, chunk):
    """The rest each pose reaches, and how long it took, whatever the chunk (1000 steps: past most rests)."""
    monkeypatch.setattr("robotcal.simulation._mujoco.SETTLE_CHUNK_STEPS", chunk)
    q = np.array([[0.3, -0.5, 0.8, 0.2, -0.4, 0.6, 0.1], [-0.6, 0.4, -0.3, 0.9, 0.2, -0.5, 0.7]])
    meas = paper.settle(q)
    t_end = paper.mj_data.time
    ref, steps, _ = _step_settle(paper, q)
    assert min(steps) > 200 and paper.mj_data.time == t_end  # each pose waited past min_time; same total time
    _assert_same(meas, ref)
    assert np.abs(paper.mj_data.qvel).max() < 1e-6  # the data is left at the settled state, as the loop leaves it


@pytest.mark.parametrize("max_time", [0.25, 0.1])  # 0.1 s: the wait runs out within the shortest wait (0.2 s)
def test_a_pose_that_does_not_settle_names_the_step_the_loop_stops_at(paper, max_time):
    q = np.array([[1.2, -0.8, 1.5, 0.9, -1.1, 0.6, 0.1]])
    with pytest.raises(SettleError, match=rf"poses\[0\] of 1 .* did not settle within {max_time:g} s") as e:
        paper.settle(q, max_time=max_time)
    t, speed = paper.mj_data.time, e.value.speed
    _, _, (t_ref, speed_ref) = _step_settle(paper, q, max_time=max_time)
    assert t == t_ref and speed == speed_ref and speed > 1e-6


def test_a_settle_without_a_shortest_wait_stops_at_the_loops_step(paper):
    """min_time=0 and a loose tolerance: chunks from the first step, and stops early in a chunk."""
    q = np.array([[0.3, -0.5, 0.8, 0.2, -0.4, 0.6, 0.1], [0.31, -0.5, 0.8, 0.2, -0.4, 0.6, 0.1]])
    meas = paper.settle(q, min_time=0.0, velocity_tol=1e-3)
    t_end = paper.mj_data.time
    ref, steps, _ = _step_settle(paper, q, velocity_tol=1e-3, min_time=0.0)
    assert paper.mj_data.time == t_end and min(steps) < 200
    _assert_same(meas, ref)


def test_a_diverging_simulation_is_refused_not_recorded(tmp_path, monkeypatch):
    """Too stiff a servo for the step: MuJoCo resets the diverged state, which must not become data."""
    monkeypatch.chdir(tmp_path)  # MuJoCo logs its warning to MUJOCO_LOG.TXT in the working directory
    sim = Simulator(load_builtin_as_built("paper-arm"), servo=ServoSettings(kp=1e9))
    with pytest.raises(SimulationError, match=r"simulation of 'paper-arm' became unstable at t = 0\.0\d\d s"):
        sim.run(SineTrajectory.paper(7), 1.0, 0.1)
    with pytest.raises(SimulationError, match=r"became unstable at t = 0\.0\d\d s"):
        sim.settle(np.full((2, 7), 0.3))


@pytest.mark.parametrize("integrator", ["IMPLICITFAST", "EULER", "IMPLICIT"])
def test_rewinding_a_chunk_leaves_the_state_and_warm_start_of_the_step_loop(integrator):
    """One forward pass from the state before a step gives its warm start, as stepping again from the chunk's start does."""
    sim = Simulator(load_builtin_as_built("paper-arm"))
    sim.mj_model.opt.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator}")
    st = _stepping.Stepper(sim.mj_model, sim.mj_data)
    sim._reset(np.zeros(7))
    ctrl = np.tile(np.full(7, 0.4), (40, 1))
    states, _, start = st.roll(ctrl)
    for i in (1, 17, 38):
        st.replay(start, ctrl[0], i + 1)
        ref = st.state(), sim.mj_data.qacc_warmstart.copy()
        sim.mj_data.qacc_warmstart[:] = 0.0  # what the data held is not what rewind leaves
        st.rewind(start, states, i, ctrl[0])
        np.testing.assert_array_equal(st.state(), ref[0])
        np.testing.assert_array_equal(sim.mj_data.qacc_warmstart, ref[1])
        assert np.abs(ref[1]).max() > 1.0  # the arm accelerates: a warm start of zeros would not pass


def test_robotcal_simulate_of_a_diverging_servo_exits_2_and_writes_nothing(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    code = main(["simulate", "--model", "paper-arm", "--as-built", "--kp", "1e9", "--out", "m.csv"])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err and not (tmp_path / "m.csv").exists()
    assert re.search(
        r"became unstable at t = 0\.0\d\d s .* joint 'shoulder_1', has kp 1e\+09 N m/rad at a 1 ms step; lower --kp or --servo-bandwidth",
        err,
    )

"""A heavy industrial arm (KR 210-class, about 1 t with a 200 kg payload) settles and calibrates.

The fixed servo gain of 2000 N m/rad cannot hold it; the load-scaled gains (bandwidth times the
joint-space inertia) and gravity compensation can. The model is our own file,
tests/models/kr210-like.yaml.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import robotcal
from robotcal import forward_kinematics
from robotcal.apps.cli import main
from robotcal.design import candidate_poses, design_poses
from robotcal.io import ServoSettings, load_robot
from robotcal.simulation import SettleError, Simulator

HEAVY = Path(__file__).parent / "models" / "kr210-like.yaml"
# what the test perturbs and identifies: every one is identifiable from tool positions with the
# base and tool frames fixed (theta6 is not: the flange point lies on axis 6)
PARAMS = ["d1", "d4", "d6", "theta1", "theta2", "theta3", "theta4", "theta5"]


@pytest.fixture(scope="module")
def heavy():
    return load_robot(HEAVY)


def test_gains_scale_to_the_load(heavy):
    sim = Simulator(heavy)
    omega = 2 * np.pi * 2.0  # the default bandwidth, Hz
    # the big joints' gains come from their largest inertia; the light wrist keeps the floor
    np.testing.assert_allclose(sim.kp, np.maximum(2000.0, omega**2 * sim.joint_inertia), rtol=1e-12)
    assert sim.kp[1] > 100 * 2000.0 and sim.kp[5] == 2000.0
    assert sim.joint_inertia[1] > 1000.0  # kg m^2 about the shoulder: a heavy arm
    assert sim.gravity_compensation  # raised gains: an industrial controller, which carries the weight
    np.testing.assert_allclose(sim.mj_model.actuator_gainprm[:, 0], sim.kp)
    np.testing.assert_allclose(-sim.mj_model.actuator_biasprm[:, 1:3], np.c_[sim.kp, sim.kv])


def test_fixed_gain_does_not_settle_and_says_where(heavy):
    sim = Simulator(heavy, servo=ServoSettings(bandwidth=0.0), settle_time=2.0)
    assert not sim.gravity_compensation and np.all(sim.kp == 2000.0)
    q = candidate_poses(heavy, 2, seed=3)
    with pytest.raises(SettleError) as e:
        sim.settle(q)
    err = e.value
    assert err.pose == 0 and err.joint in heavy.joint_names and err.speed > 1e-6 and err.settle_time == 2.0
    msg = str(err)
    assert msg.startswith("poses[0] of 2") and f"joint {err.joint!r} still moves" in msg
    for advice in ("settle_time=", "bandwidth=", "gravity_compensation=True"):
        assert advice in msg


@pytest.mark.slow
def test_heavy_arm_settles_where_sent_and_records_its_state(heavy):
    q = candidate_poses(heavy, 6, seed=3)
    sim = Simulator(heavy)
    data = sim.settle(q)
    # with gravity compensation it comes to rest at the commands; what is recorded is the state
    assert np.abs(data.q - q).max() < 1e-5
    np.testing.assert_allclose(data.position, forward_kinematics(heavy, data.q)[:, :3, 3], atol=1e-12, rtol=0)
    assert data.meta["servo"]["gravity_compensation"] is True and len(data.meta["servo"]["kp"]) == 6
    # without it, the scaled gains still hold the arm, which sags under its weight
    sag = Simulator(heavy, servo=ServoSettings(gravity_compensation=False)).settle(q[:3])
    assert 1e-3 < np.abs(sag.q - q[:3]).max() < 0.3
    np.testing.assert_allclose(sag.position, forward_kinematics(heavy, sag.q)[:, :3, 3], atol=1e-12, rtol=0)


@pytest.mark.slow
def test_heavy_arm_calibrates_from_designed_poses(heavy):
    """Noise-free: d and joint-offset errors of millimetres and milliradians recovered to 1e-9."""
    rng = np.random.default_rng(11)
    phi = heavy.parameters.copy()
    idx = [heavy.parameter_index(p) for p in PARAMS]
    phi[idx] += 1e-3 * rng.uniform(-2, 2, len(idx))  # up to 2 mm and 2 mrad
    truth = heavy.with_parameters(phi)
    plan = design_poses(heavy, candidate_poses(heavy, 150, seed=4), 10, ",".join(PARAMS))
    data = Simulator(truth).settle(plan.q)  # the as-built arm, measured where the design sends it
    result = robotcal.identify(heavy, data, ",".join(PARAMS))
    assert result.status == "converged" and not result.unidentifiable
    assert sorted(result.names) == sorted(PARAMS)
    err = np.abs(np.array(result.identified) - phi[[heavy.parameter_index(n) for n in result.names]])
    assert err.max() < 1e-9, dict(zip(result.names, err))
    held = candidate_poses(heavy, 20, seed=5)
    calibrated = result.calibrated_model(heavy)
    gap = forward_kinematics(calibrated, held)[:, :3, 3] - forward_kinematics(truth, held)[:, :3, 3]
    assert np.abs(gap).max() < 1e-9


def test_cli_settle_failure_names_pose_joint_and_options(tmp_path, capsys):
    code = main(
        [
            "simulate",
            "--model",
            str(HEAVY),
            "--random",
            "2",
            "--servo-bandwidth",
            "0",
            "--settle-time",
            "1",
            "--out",
            str(tmp_path / "m.npz"),
        ]
    )
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err
    line = [ln for ln in err.splitlines() if ln.strip()]
    assert len(line) == 1, err
    assert "pose 1 of 2 (--random)" in line[0] and "did not settle within 1 s: joint '" in line[0]
    for flag in ("--settle-time", "--servo-bandwidth", "--kp", "--gravity-compensation on"):
        assert flag in line[0]
    assert not (tmp_path / "m.npz").exists()
    # with the defaults the same poses settle, and the gains are written with the data
    code = main(["simulate", "--model", str(HEAVY), "--random", "2", "--out", str(tmp_path / "m.npz"), "--json"])
    out = capsys.readouterr().out
    assert code == 0 and '"gravity_compensation": true' in out
    data, _ = robotcal.read_measurements(tmp_path / "m.npz", load_robot(HEAVY))
    assert data.meta["servo"]["kp"][1] > 2000.0

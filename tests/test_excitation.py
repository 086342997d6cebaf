"""Excitation trajectories: the Fourier series in closed form, its limits at every time, the optimised design."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from dynamics_standin import MujocoRegressor
from robotcal.core import DataError
from robotcal.design import (
    FourierTrajectory,
    base_columns,
    excitation_limits,
    fit_to_limits,
    limit_violations,
    optimise_excitation,
    random_excitation,
    regressor_score,
    sample_times,
)
from robotcal.io import load_builtin


@pytest.fixture(scope="module")
def ur5e():
    return load_builtin("ur5e")


def _limits(model):
    return excitation_limits(model, velocity=1.5, acceleration=5.0)


def test_closed_form_derivatives_match_finite_differences():
    rng = np.random.default_rng(3)
    tr = FourierTrajectory(0.3, rng.normal(size=(4, 5)), rng.normal(size=(4, 5)), rng.normal(size=4))
    t, h = np.linspace(0.0, 7.0, 41), 1e-5
    q, qd, qdd = tr.evaluate(t)
    fd_qd = (tr(t + h) - tr(t - h)) / (2 * h)
    fd_qdd = (tr.evaluate(t + h)[1] - tr.evaluate(t - h)[1]) / (2 * h)
    assert np.max(np.abs(fd_qd - qd)) < 1e-7 * np.max(np.abs(qd))
    assert np.max(np.abs(fd_qdd - qdd)) < 1e-7 * np.max(np.abs(qdd))
    assert np.allclose(tr(t + tr.period), q, atol=1e-12)  # periodic


def test_random_excitation_starts_and_ends_at_rest(ur5e):
    tr = random_excitation(_limits(ur5e), base_frequency=0.1, harmonics=5, seed=4)
    _, qd, qdd = tr.evaluate([0.0, tr.period])
    assert np.max(np.abs(qd)) < 1e-12 and np.max(np.abs(qdd)) < 1e-12


@pytest.mark.parametrize("fill", [False, True])
def test_limits_hold_at_every_time_and_the_fill_is_tight(ur5e, fill):
    """The guaranteed bounds hold on a grid 50 times denser than the check's; the tightest limit is met within 0.5 %."""
    lim = _limits(ur5e)
    tr = random_excitation(lim, base_frequency=0.1, harmonics=6, seed=7, fill=fill)
    q, qd, qdd = tr.evaluate(np.linspace(0.0, tr.period, 64 * 6 * 50))
    lo, hi = lim.position[:, 0], lim.position[:, 1]
    use = np.stack(
        [
            (q.max(0) - tr.offset) / (hi - tr.offset),
            (tr.offset - q.min(0)) / (tr.offset - lo),
            np.abs(qd).max(0) / lim.velocity,
            np.abs(qdd).max(0) / lim.acceleration,
        ]
    )
    assert use.max() <= 1.0 and limit_violations(tr, lim) == []
    tight = use.max(axis=0)  # each joint's tightest limit
    assert (tight.min() if fill else tight.max()) > 0.995
    assert limit_violations(tr.scaled(1.01), lim)  # 1 % more breaks some limit, and it is reported


def test_fit_to_limits_refuses_an_offset_outside_the_range(ur5e):
    lim = _limits(ur5e)
    tr = random_excitation(lim, base_frequency=0.1, harmonics=3, seed=0)
    with pytest.raises(DataError, match="offset of joint 2"):
        fit_to_limits(replace(tr, offset=np.r_[0.0, 100.0, np.zeros(4)]), lim)


def test_limits_need_speed_options_when_the_model_has_none(ur5e):
    with pytest.raises(DataError, match="velocity= is needed"):
        excitation_limits(ur5e, acceleration=1.0)
    with pytest.raises(DataError, match="acceleration= must be a positive limit"):
        excitation_limits(ur5e, velocity=1.0, acceleration=[1.0, -1.0, 1, 1, 1, 1])


def test_the_smooth_bound_is_within_its_stated_distance_of_the_log_condition_number():
    from robotcal.design import smooth_log_cond

    rng = np.random.default_rng(2)
    for p in (5.0, 20.0, 80.0):
        for _ in range(5):
            Y = rng.normal(size=(60, 12)) * rng.uniform(0.1, 10, 12)
            c = np.log(regressor_score(Y))
            assert c <= smooth_log_cond(Y, p) <= c + 2 * np.log(12) / p + 1e-12
    Y[:, 3] = 2 * Y[:, 1]
    assert smooth_log_cond(Y) > 30  # (numerically) rank deficient: no bound below the condition number


def test_base_columns_find_the_independent_ones():
    rng = np.random.default_rng(1)
    Y = rng.normal(size=(50, 4))
    Y = np.column_stack([Y, Y[:, 0] - 2 * Y[:, 2], np.zeros(50), 1e-18 * rng.normal(size=50)])
    assert len(base_columns(Y)) == 4
    assert regressor_score(Y[:, base_columns(Y)]) < 1e3


@pytest.mark.slow
def test_a_short_optimisation_lowers_the_condition_number_within_the_limits(ur5e):
    arm = replace(ur5e, joints=ur5e.joints[:3])
    reg, lim = MujocoRegressor(arm), _limits(arm)
    d = optimise_excitation(reg, lim, duration=10.0, harmonics=3, samples=30, max_evaluations=150, seed=1)
    assert d.score < 0.9 * d.start_score
    assert limit_violations(d.trajectory, lim) == []
    q, qd, qdd = d.trajectory.evaluate(sample_times(10.0, 30))
    assert np.isclose(regressor_score(reg(q, qd, qdd)[:, d.columns]), d.score)


@pytest.mark.slow
def test_the_log_determinant_criterion(ur5e):
    arm = replace(ur5e, joints=ur5e.joints[:3])
    reg, lim = MujocoRegressor(arm), _limits(arm)
    d = optimise_excitation(reg, lim, duration=10.0, harmonics=3, samples=30, max_evaluations=80, criterion="logdet")
    q, qd, qdd = d.trajectory.evaluate(sample_times(10.0, 30))
    Y = reg(q, qd, qdd)[:, d.columns]
    assert np.isclose(d.score, -np.linalg.slogdet(Y.T @ Y)[1]) and d.score < d.start_score - 0.5
    with pytest.raises(DataError, match="criterion= must be one of cond, logdet"):
        optimise_excitation(reg, lim, duration=10.0, criterion="trace")


@pytest.mark.slow
def test_max_evaluations_caps_every_regressor_call(ur5e):
    """The cap counts the reference columns, the starts and the refinement: 25 calls for 25, not 31; the score is
    that of the trajectory returned (no call after the cap to compute it)."""
    lim = excitation_limits(replace(ur5e, joints=ur5e.joints[:2]), velocity=1.5, acceleration=5.0)
    calls = []

    def reg(q, qd, qdd):  # a cheap regressor: 2 joints, 5 columns of the motion
        calls.append(1)
        cols = np.stack([qdd[:, 0], qdd[:, 1], qd[:, 0], qd[:, 1], np.sin(q[:, 0]) * qdd[:, 1]], axis=-1)
        Y = np.zeros((len(q), 2, 5))
        Y[:, 0], Y[:, 1] = cols, cols * np.r_[0.3, 1.0, -0.5, 2.0, 0.7]
        return Y.reshape(-1, 5)

    for cap, starts in ((25, 3), (5, 4)):
        calls.clear()
        d = optimise_excitation(reg, lim, duration=5.0, harmonics=3, samples=20, max_evaluations=cap, starts=starts)
        assert len(calls) == d.evaluations == cap
        q, qd, qdd = d.trajectory.evaluate(sample_times(5.0, 20))
        assert np.isclose(regressor_score(reg(q, qd, qdd)[:, d.columns]), d.score) and d.score <= d.start_score
    calls.clear()
    d = optimise_excitation(reg, lim, duration=5.0, harmonics=3, samples=20, max_evaluations=0, starts=2)
    assert len(calls) == d.evaluations == 3 and d.score == d.start_score  # 0: the best start, no refinement
    with pytest.raises(DataError, match=r"max_evaluations= 0 \(no refinement\) or at least 1 \+ starts="):
        optimise_excitation(reg, lim, duration=5.0, max_evaluations=3, starts=3)


@pytest.mark.study
def test_optimised_excitation_is_five_times_better_conditioned_than_random(ur5e):
    """UR5e, the joint-torque regressor of robotcal.kinematics (inertia and friction, 58 base columns): the
    optimised trajectory (3,000 evaluations, the first half on the smooth bound) against the median of 7 random
    Fourier trajectories of the same length, harmonics and limits, scaled by one factor to the tightest limit
    (measured 13.8x to 14.8x on seeds 0 to 2) or each joint to its own (5.3x to 5.7x; 4.9x to 5.2x without the
    smooth bound, see docs/torque-logs.md)."""
    from robotcal.kinematics import torque_regressor
    from robotcal.model import with_dynamics

    nominal = with_dynamics(ur5e)

    def reg(q, qd, qdd):
        Y = torque_regressor(nominal, q, qd, qdd)
        return Y.reshape(-1, Y.shape[-1])

    lim = _limits(ur5e)
    d = optimise_excitation(reg, lim, duration=10.0, harmonics=5, samples=40, max_evaluations=3000, seed=0)
    assert len(d.columns) == 58
    t = sample_times(10.0, 40)
    random = {
        fill: np.median(
            [
                regressor_score(
                    reg(*random_excitation(lim, base_frequency=0.1, harmonics=5, seed=s, fill=fill).evaluate(t))[
                        :, d.columns
                    ]
                )
                for s in range(7)
            ]
        )
        for fill in (False, True)
    }
    assert d.score * 5 <= random[True] <= random[False], (d.score, random)  # the stricter baseline too
    dense = sample_times(10.0, 400)  # not a property of the 40 evaluation times only
    assert regressor_score(reg(*d.trajectory.evaluate(dense))[:, d.columns]) <= 1.2 * d.score
    assert limit_violations(d.trajectory, lim) == []
    q, qd, qdd = d.trajectory.evaluate(np.linspace(0, 10, 20001))
    assert np.all(np.abs(qd) <= lim.velocity) and np.all(np.abs(qdd) <= lim.acceleration)


@pytest.fixture
def standin_regressor(monkeypatch):
    """The CLI's regressor (robotcal.kinematics.torque_regressor, (N, n, K)) replaced by the MuJoCo stand-in."""
    import robotcal.kinematics

    cache: dict[str, MujocoRegressor] = {}

    def fake(model, q, qd, qdd):
        Y = cache.setdefault(model.name, MujocoRegressor(model))(q, qd, qdd)
        return Y.reshape(q.shape[0], q.shape[1], -1)

    monkeypatch.setattr(robotcal.kinematics, "torque_regressor", fake, raising=False)


@pytest.mark.slow
def test_excite_command_writes_the_trajectory_it_designed(tmp_path, standin_regressor, capsys, ur5e):
    import json

    from robotcal.apps.cli import main
    from robotcal.io import read_trajectory_header

    out = tmp_path / "traj.csv"
    argv = ["excite", "--model", "ur5e", "--duration", "10", "--harmonics", "3", "--samples", "30"]
    assert main([*argv, "--evaluations", "60", "--max-velocity", "0.8", "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["velocity_limit"] == "0.8 rad/s (--max-velocity)"
    assert "the model has none" in summary["acceleration_limit"]
    tr = FourierTrajectory.from_dict(read_trajectory_header(out))
    rows = np.loadtxt(out, delimiter=",", comments="#", skiprows=4)
    assert rows.shape == (1001, 1 + 3 * 6)
    q, qd, qdd = tr.evaluate(rows[:, 0])
    assert np.allclose(rows[:, 1:], np.hstack([q, qd, qdd]), rtol=1e-10, atol=1e-11)
    assert np.abs(qd).max() <= 0.8 and np.abs(qdd).max() <= 3.0
    assert np.isclose(summary["score"], summary["score"]) and summary["score"] <= summary["start_score"]


def test_excite_command_refuses_bad_options(tmp_path, capsys):
    from robotcal.apps.cli import main

    out = str(tmp_path / "t.csv")
    assert main(["excite", "--model", "ur5e", "--duration", "10", "--harmonics", "1", "--out", out]) == 2
    assert "--harmonics must be at least 2" in capsys.readouterr().err
    assert main(["excite", "--model", "ur5e", "--duration", "10", "--max-velocity", "1,-1", "--out", out]) == 2
    assert "--max-velocity must be positive" in capsys.readouterr().err
    assert main(["excite", "--model", "ur5e", "--duration", "10", "--evaluations", "3", "--out", out]) == 2
    assert "it must be at least 4 (or 0: no refinement), got 3" in capsys.readouterr().err


@pytest.mark.slow
def test_an_excitation_file_drives_the_torque_simulation(tmp_path, standin_regressor, capsys, ur5e):
    """robotcal excite, then simulate --kind torque --excitation: the log follows the designed trajectory."""
    from robotcal.apps.cli import main
    from robotcal.io import read_torque_log

    traj, log = tmp_path / "traj.csv", tmp_path / "log.csv"
    argv = ["excite", "--model", "ur5e", "--duration", "4", "--harmonics", "3", "--samples", "20"]
    assert main([*argv, "--evaluations", "20", "--out", str(traj), "--quiet"]) == 0
    argv = ["simulate", "--model", "ur5e", "--kind", "torque", "--duration", "4", "--viscous", "0.3"]
    assert main([*argv, "--excitation", str(traj), "--out", str(log), "--quiet"]) == 0
    rows = np.loadtxt(traj, delimiter=",", comments="#", skiprows=4)
    L = read_torque_log(log, ur5e)
    k = np.searchsorted(L.time, rows[:, 0] - 1e-9)
    assert np.max(np.abs(L.q[k] - rows[:, 1:7])) < 1e-3  # tracking within 1 mrad


@pytest.mark.slow
def test_excite_with_the_joint_torque_regressor(tmp_path, capsys):
    """robotcal excite on the joint-torque regressor lowers the condition number within the limits."""
    import json

    from robotcal.apps.cli import main

    out = tmp_path / "traj.csv"
    argv = ["excite", "--model", "ur5e", "--duration", "10", "--harmonics", "4", "--samples", "40"]
    assert main([*argv, "--evaluations", "100", "--out", str(out), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["score"] < 0.5 * s["start_score"]  # 0.26 after 100 evaluations
    rows = np.loadtxt(out, delimiter=",", comments="#", skiprows=4)
    assert np.abs(rows[:, 7:13]).max() <= 1.0 and np.abs(rows[:, 13:19]).max() <= 3.0

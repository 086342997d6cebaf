"""The issue's figures for compensation on paper-arm: calibrate d, a, alpha and the offsets on an as-built arm,
then send 100 random reachable targets to the simulated as-built arm with nominal and with compensated commands."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("mujoco")

from robotcal.design import candidate_poses, compensate, design_poses  # noqa: E402
from robotcal.io import load_builtin  # noqa: E402
from robotcal.kinematics import forward_kinematics  # noqa: E402
from robotcal.simulation import Simulator, as_built_truth  # noqa: E402
from robotcal.workflow import calibrate  # noqa: E402

TARGETS = 100
NOISE = 5e-5  # 0.05 mm per axis


@pytest.fixture(scope="module")
def design():
    """paper-arm and 50 poses designed for its DH parameters (O1, from 1000 seeded candidates)."""
    model = load_builtin("paper-arm")
    plan = design_poses(model, candidate_poses(model, 1000, seed=0), 50, "dh")
    return model, plan.q


def _trial(model, poses, seed: int, noise: float):
    """One as-built arm (1 mm, 1 mrad errors; seeded), measured at ``poses`` (positions only), calibrated
    (``dh`` and the frames), then 100 random reachable targets compensated and verified in MuJoCo."""
    truth = as_built_truth(model, errors=(1e-3, 1e-3), seed=seed)
    data = replace(Simulator(truth).settle(poses), orientation=None)  # a laser tracker: positions only
    if noise:
        data = data.with_noise(noise, seed=seed)
    c = calibrate(model, data, "dh", holdout=0, seed=seed)
    lim = model.joint_limits
    q = np.random.default_rng(seed + 100).uniform(0.8 * lim[:, 0], 0.8 * lim[:, 1], (TARGETS, model.n_joints))
    targets = forward_kinematics(truth, q)[:, :3, 3]  # reachable by the as-built arm
    comp = compensate(c.calibrated, targets, nominal=c.before_model, truth=truth, uncertainty=(c.model, c.result))
    return truth, c, comp


@pytest.mark.slow
def test_noise_free_compensation_is_below_0_05_mm_and_10x_below_nominal(design):
    model, poses = design
    truth, c, comp = _trial(model, poses, seed=0, noise=0.0)
    names = set(c.result.names)
    for family in ("theta", "d", "a", "alpha"):  # the offsets, d, a and alpha are identified
        assert sum(n.rstrip("0123456789") == family for n in names) >= 5, (family, sorted(names))
    q = np.random.default_rng(1).uniform(-1.0, 1.0, (200, model.n_joints))
    gap = np.linalg.norm(forward_kinematics(c.calibrated, q)[:, :3, 3] - forward_kinematics(truth, q)[:, :3, 3], axis=1)
    assert gap.max() < 1e-7  # noise-free: the calibrated kinematics are the as-built ones
    assert comp.compensated.status == ("reached",) * TARGETS
    v = comp.verification
    assert v is not None and len(v.compared) >= 90  # a few targets at full stretch are beyond the nominal arm
    assert v.compensated_error.mean() < 5e-5
    assert v.compensated_error.mean() * 10 <= v.nominal_error.mean()
    assert v.steady_state["max_joint_error"] <= 1e-9 and v.steady_state["max_tool_error_m"] < 1e-9


def _ratio(comps) -> float:
    """Achieved RMS over predicted (the position uncertainty and the controller's steady-state error)."""
    e = np.concatenate([c.verification.compensated_error for c in comps])
    pred = np.concatenate([c.verification.predicted_std for c in comps])
    steady = max(c.verification.steady_state["max_tool_error_m"] for c in comps)
    return float(np.sqrt(np.mean(e**2)) / np.sqrt(np.mean(pred**2) + steady**2))


@pytest.mark.slow
def test_with_noise_the_achieved_rms_is_the_predicted_uncertainty(design):
    model, poses = design
    _, c, comp = _trial(model, poses, seed=0, noise=NOISE)
    v = comp.verification
    assert v is not None and v.predicted_std is not None
    assert 1e-5 < np.sqrt(np.mean(v.compensated_error**2)) < 1e-4  # tens of micrometres
    assert abs(_ratio([comp]) - 1.0) < 0.2
    assert v.compensated_error.mean() * 10 <= v.nominal_error.mean()


@pytest.mark.study
def test_with_noise_the_achieved_rms_is_the_predicted_uncertainty_over_seeds(design):
    """Pooled over five as-built arms and noise draws (one arm's error is one draw of the parameter error)."""
    model, poses = design
    comps = [_trial(model, poses, seed=s, noise=NOISE)[2] for s in range(5)]
    assert abs(_ratio(comps) - 1.0) < 0.2

"""Parallel consecutive axes: the Hayati parameterisation keeps a UR5e calibration meaningful."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from conftest import calibration_space, measure, perturbed
from robotcal import forward_kinematics, identify, load_builtin
from robotcal.design import candidate_poses, design_poses
from robotcal.model import RobotModel

SIGMA = 5e-5


@pytest.fixture(scope="module")
def ur5e():
    model = load_builtin("ur5e")
    truth = perturbed(model, np.random.default_rng(3))  # errors in every parameter, beta included
    fit_q = design_poses(model, candidate_poses(model, 2000, seed=4), 40, "all").q
    held = measure(truth, candidate_poses(model, 300, seed=5), SIGMA, 2)
    return model, truth, measure(truth, fit_q, SIGMA, 1), held


def _heldout_rms(model, res, held):
    """Held-out RMS position error of ``model`` as the fit ``res`` left it (device frame included)."""
    e = forward_kinematics(res.calibrated_model(model), held.q)[:, :3, 3] - held.position
    return float(np.sqrt(np.mean(np.sum(e**2, axis=1))))


@pytest.mark.slow
def test_ur5e_rows_2_and_3_are_hayati(ur5e):
    model = ur5e[0]
    assert [j.beta is not None for j in model.joints] == [False, True, True, False, False, False]
    assert {"beta2", "beta3"} <= set(model.parameter_names)


@pytest.mark.slow
def test_ur5e_calibration_gives_small_lengths_and_reaches_the_noise_floor(ur5e):
    model, truth, data, held = ur5e
    res = identify(model, data, "all")
    assert res.converged
    space = calibration_space(model)
    idx = [space.index(n) for n in res.names]
    lengths = [k for k, u in enumerate(res.units) if u == "m"]
    assert np.abs(res.identified[lengths] - space.nominal[idx][lengths]).max() < 10e-3
    floor = np.sqrt(3) * SIGMA
    assert _heldout_rms(model, res, held) < 1.1 * floor


def test_plain_dh_cannot_represent_the_tilt(ur5e):
    """Without beta, the as-built tilt between parallel axes has no small DH equivalent."""
    model, truth, data, held = ur5e
    plain = RobotModel(
        model.name, tuple(replace(j, beta=None, hayati=False) for j in model.joints), base=model.base, tool=model.tool
    )
    res = identify(plain, data, "all", method="levenberg-marquardt", max_iterations=200)
    assert _heldout_rms(plain, res, held) > 2 * np.sqrt(3) * SIGMA

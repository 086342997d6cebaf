"""6-DoF measurements, per-axis weights and measurement covariance."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import measure, perturbed
from robotcal import forward_kinematics, identify, load_builtin
from robotcal.core import DataError, rotation_angle
from robotcal.design import candidate_poses


@pytest.mark.slow
def test_orientation_data_determine_the_tool_frame():
    model = load_builtin("franka-panda")
    truth = perturbed(model, np.random.default_rng(30))
    q = candidate_poses(model, 40, seed=31)
    pos_only = identify(model, measure(truth, q), "all")
    assert {"tool_rx", "tool_ry", "tool_rz"} <= set(pos_only.unidentifiable)
    res = identify(model, measure(truth, q, orientation=True), "all")
    assert res.converged and res.residuals.shape == (40, 6)
    lost = set(res.unidentifiable)
    assert not {"tool_rx", "tool_ry"} & lost
    assert ("tool_rz" in lost) != ("theta7" in lost)  # the same rotation about the last axis
    held = candidate_poses(model, 200, seed=32)
    T, Tt = forward_kinematics(res.calibrated_model(model), held), forward_kinematics(truth, held)
    assert np.abs(T[:, :3, 3] - Tt[:, :3, 3]).max() < 1e-9
    assert rotation_angle(np.swapaxes(T[:, :3, :3], 1, 2) @ Tt[:, :3, :3]).max() < 1e-9


@pytest.mark.study  # a multi-seed study (200 fits): make test-studies
def test_known_covariance_gives_honest_standard_errors():
    model = load_builtin("franka-panda")
    truth = perturbed(model, np.random.default_rng(33), names=["d1", "d3", "d5", "a4", "a7", "tool_rx"])
    q = candidate_poses(model, 40, seed=34)
    clean = measure(truth, q, orientation=True)
    sp, so = 5e-5, 1e-4
    cov = np.diag([sp**2] * 3 + [so**2] * 3)
    fits, stds = [], []
    for seed in range(200):
        noisy = clean.with_noise(sp, orientation_sigma=so, seed=seed)
        res = identify(model, noisy, "d1 d3 d5 a4 a7 tool_rx", covariance=cov)
        assert res.noise_sigma_source == "given" and res.noise_sigma == 1.0
        fits.append(res.identified)
        stds.append(res.std)
    ratio = np.std(fits, axis=0) / np.mean(stds, axis=0)
    assert np.all((ratio > 0.8) & (ratio < 1.2)), ratio
    # per-axis weights equal to the inverse variances give the same estimate, sigma estimated (~1): exactly
    # without a prior, and with one to the prior's weight, which the noise level it is scaled with sets
    w = identify(model, noisy, "d1 d3 d5 a4 a7 tool_rx", weights=1 / np.diag(cov))
    np.testing.assert_allclose(w.identified, res.identified, atol=1e-9)
    off = [
        identify(model, noisy, "d1 d3 d5 a4 a7 tool_rx", prior="off", **kw)
        for kw in ({"covariance": cov}, {"weights": 1 / np.diag(cov)})
    ]
    np.testing.assert_allclose(off[0].identified, off[1].identified, atol=1e-12)
    assert w.noise_sigma_source == "estimated" and 0.6 < w.noise_sigma < 1.4


def test_levenberg_marquardt_and_gauss_newton_agree():
    model = load_builtin("franka-panda")
    truth = perturbed(model, np.random.default_rng(35))
    data = measure(truth, candidate_poses(model, 50, seed=36), 5e-5, 0)
    gn = identify(model, data, "dh", method="gauss-newton")
    lm = identify(model, data, "dh", method="levenberg-marquardt")
    assert gn.converged and lm.converged and gn.names == lm.names
    np.testing.assert_allclose(lm.identified, gn.identified, atol=1e-9)


def test_bad_weighting_input():
    model = load_builtin("franka-panda")
    data = measure(model, candidate_poses(model, 10, seed=1))
    with pytest.raises(DataError, match="weights must be 3 positive numbers"):
        identify(model, data, "d*", weights=[1, 1])
    with pytest.raises(DataError, match="not positive definite"):
        identify(model, data, "d*", covariance=np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(DataError, match="not both"):
        identify(model, data, "d*", weights=[1, 1, 1], covariance=np.eye(3))
    with pytest.raises(DataError, match="no orientation"):
        identify(model, data, "d*", use_orientation=True)

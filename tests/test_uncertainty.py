"""Uncertainty: predicted covariance against Monte Carlo, correlations, task-space accuracy."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import base_set, calibration_space, measure, perturbed_vector
from robotcal import forward_kinematics, identify, load_builtin
from robotcal.design import candidate_poses, design_poses
from robotcal.identification import accuracy_map, position_std
from robotcal.kinematics import compile_chain

SIGMA = 5e-5  # 0.05 mm


@pytest.fixture(scope="module")
def monte_carlo():
    return monte_carlo_study()


def monte_carlo_study(trials: int = 500):
    """500 noisy calibrations of a KUKA iiwa 14 (7-DoF) from the same 80 designed poses.

    ``python tests/test_uncertainty.py`` prints the figures the tests check.
    """
    model = load_builtin("kuka-iiwa14")
    pool = candidate_poses(model, 1500, seed=10)
    fit_q = design_poses(model, pool, 80, "all").q
    names = base_set(model, fit_q, "all")
    phi_true = perturbed_vector(model, np.random.default_rng(11), names=names)
    truth = model.with_parameters(phi_true)
    held_q = candidate_poses(model, 200, seed=12)
    clean, held_clean = measure(truth, fit_q), measure(truth, held_q)
    est, covs, held_rms = [], [], []
    for trial in range(trials):
        seeds = np.random.SeedSequence(trial).spawn(2)
        res = identify(model, clean.with_noise(SIGMA, seed=seeds[0]), names, prior="off")  # the LS estimator's scatter
        assert res.converged and res.names == names
        est.append(res.identified)
        covs.append(res.covariance)
        held = held_clean.with_noise(SIGMA, seed=seeds[1])
        e = forward_kinematics(res.calibrated_model(model), held.q)[:, :3, 3] - held.position
        held_rms.append(np.sqrt(np.mean(np.sum(e**2, axis=1))))
    return model, phi_true, names, np.array(est), np.array(covs), np.array(held_rms), res


@pytest.mark.study  # a multi-seed study: make test-studies
def test_predicted_covariance_matches_monte_carlo(monte_carlo):
    model, phi_true, names, est, covs, _, _ = monte_carlo
    space = calibration_space(model)  # the robot's parameters and the device frame
    scales = space.scales[[space.index(n) for n in names]]
    S = np.diag(1 / scales)  # compare lengths and angles in their nominal uncertainties
    empirical = S @ np.cov(est.T) @ S
    predicted = S @ covs.mean(axis=0) @ S
    ratio = np.trace(empirical) / np.trace(predicted)
    assert 0.85 <= ratio <= 1.15, ratio
    # unbiased: the mean estimate is the truth, within its Monte Carlo error
    truth_vec = phi_true[[space.index(n) for n in names]]
    z = (est.mean(axis=0) - truth_vec) / (est.std(axis=0) / np.sqrt(len(est)))
    assert np.abs(z).max() < 4.5


@pytest.mark.study  # a multi-seed study: make test-studies
def test_held_out_error_reaches_the_noise_floor(monte_carlo):
    *_, held_rms, _ = monte_carlo
    floor = np.sqrt(3) * SIGMA
    assert floor <= held_rms.mean() <= 1.1 * floor, held_rms.mean() / floor


@pytest.mark.study  # the 500-trial Monte Carlo: make test-studies
def test_accuracy_map_predicts_the_actual_scatter(monte_carlo):
    model, _, names, est, covs, _, res = monte_carlo
    amap = accuracy_map(model, res, 200, seed=3)
    assert amap.q.shape == (200, 7) and amap.std.shape == (200,) and np.all(amap.std > 0)
    summary = amap.to_dict()
    assert summary["samples"] == 200 and summary["median_mm"] <= summary["p95_mm"] <= summary["max_mm"]
    # predicted position std at some configurations against the scatter of the 500 fits there
    q = amap.q[:5]
    space = calibration_space(model)
    chain = compile_chain(model, space)
    pos = []
    for e in est[:500]:
        phi = space.nominal
        phi[[space.index(n) for n in names]] = e
        pos.append(forward_kinematics(chain, q, phi)[:, :3, 3])
    scatter = np.sqrt(np.sum(np.var(np.array(pos), axis=0), axis=1))
    np.testing.assert_allclose(position_std(model, res, q), scatter, rtol=0.2)


def test_correlations_are_flagged_for_the_paper_poses():
    from robotcal import load_builtin_as_built
    from robotcal.apps.demo import DURATION_S, SAMPLE_DT_S
    from robotcal.design import select_from_trajectory
    from robotcal.simulation import Simulator, SineTrajectory

    design = load_builtin("paper-arm")
    rec = Simulator(load_builtin_as_built("paper-arm")).run(SineTrajectory.paper(7), DURATION_S, SAMPLE_DT_S)
    data = rec.subset(select_from_trajectory(design, rec, 14)).with_noise(SIGMA, seed=0)
    # all seven d, as the paper fits them
    res = identify(design, data, "d*", prior="off")
    pairs = {(a, b) for a, b, _ in res.high_correlations()}
    assert ("d3", "d5") in pairs
    assert np.allclose(np.diag(res.correlation), 1.0) and np.all(np.abs(res.correlation) <= 1 + 1e-12)
    assert any("highly correlated" in w for w in res.warnings)
    assert any("amplified" in w and "d3" in w for w in res.warnings) and res.std.max() > 5e-4
    # by default nothing is held: the estimated prior bounds the weak combination, and every standard
    # error is below the prior's and below the least-squares one
    off = res
    res = identify(design, data, "d*")
    assert res.converged and res.unidentifiable == []
    assert np.all(res.std < off.std) and res.std.max() < res.prior["families"]["length"]["std"]


if __name__ == "__main__":
    model, phi_true, names, est, covs, held, res = monte_carlo_study()
    space = calibration_space(model)
    S = np.diag(1 / space.scales[[space.index(n) for n in names]])
    ratio = np.trace(S @ np.cov(est.T) @ S) / np.trace(S @ covs.mean(axis=0) @ S)
    print(
        f"{len(names)} base parameters, 500 trials at 0.05 mm: trace(empirical)/trace(predicted) = {ratio:.3f}; "
        f"held-out RMS / noise floor = {held.mean() / (np.sqrt(3) * SIGMA):.3f}; condition number {res.condition_number:.3g}"
    )


def test_predicted_std_cannot_go_negative_for_a_near_singular_covariance():
    """Issue 7, item 1: ``J C J^T`` formed directly loses its sign to rounding when ``C`` spans
    16 orders of magnitude along a direction the tool barely feels; propagated through the
    covariance factor it cannot."""
    from dataclasses import replace

    from robotcal.identification import position_covariance
    from robotcal.kinematics import parameter_jacobian

    model = load_builtin("ur5e")
    res = identify(model, measure(model, candidate_poses(model, 30, seed=6), 5e-5, seed=7), "joint_offsets")
    idx = [model.parameter_index(n) for n in res.names]
    rng = np.random.default_rng(0)
    q0 = candidate_poses(model, 1, seed=5)
    q = q0 + 1e-9 * rng.normal(size=(200, model.n_joints))  # poses where direction v is invisible
    v = np.linalg.svd(parameter_jacobian(model, q0, res.parameters)[1][0][:3][:, idx])[2][-1]
    L = np.vstack([1e8 * v, 1e-6 * rng.normal(size=(len(idx) - 1, len(idx)))])
    bad = replace(res, covariance=L.T @ L, covariance_factor=L)
    Jp = parameter_jacobian(model, q, res.parameters)[1][:, :3, idx]
    direct = np.trace(np.einsum("nij,jk,nlk->nil", Jp, bad.covariance, Jp), axis1=1, axis2=2)
    std = position_std(model, bad, q)
    assert np.any(direct < 0)  # the hazard is real for this covariance...
    assert np.all(np.isfinite(std)) and np.all(std >= 0)  # ...and the factor avoids it
    assert np.all(np.linalg.eigvalsh(position_covariance(model, bad, q)) >= -1e-12 * max(std.max(), 1e-30) ** 2)

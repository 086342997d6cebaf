"""The estimated prior with its family factor integrated out: the quadrature against a brute-force one, the
posterior's coverage where the answer is known (the truth drawn from the prior), and the paper's case
(14 sine poses of paper-arm, d*, 0.05 mm), where the seeds not better than nominal are those whose data
point the wrong way along the one direction the poses barely see."""

from __future__ import annotations

import numpy as np
import pytest

from robotcal import identify
from robotcal.apps.demo import DURATION_S, SAMPLE_DT_S, heldout_trajectory
from robotcal.design import select_from_trajectory
from robotcal.identification import PriorState
from robotcal.identification._prior import (
    FACTOR_BOUNDS,
    HYPER_LOG_STD,
    _posterior,
    estimate,
    evidence_fixed_point,
    marginal_factors,
    neg_log_evidence,
)
from robotcal.io import load_as_built, load_model, resolve_model_path
from robotcal.kinematics import forward_kinematics
from robotcal.simulation import Simulator, SineTrajectory
from robotcal.validation import predicted_model_rms


def _linear(seed, n=40, k=8, lam=2.0, weak=True):
    rng = np.random.default_rng(seed)
    J = rng.normal(size=(n, k)) * (np.geomspace(3, 0.05, k) if weak else 1.0)
    z = rng.normal(0, lam, k)
    return J, J @ z + rng.normal(0, 1.0, n), z


@pytest.mark.slow
def test_marginal_factors_match_a_brute_force_quadrature():
    """The diagonalised evaluation on the grid agrees with the exact evidence (neg_log_evidence) at each point."""
    J, y, _ = _linear(0)
    J = np.hstack([J, np.random.default_rng(1).normal(size=(40, 2))])  # a second family and a flat parameter
    v0 = np.array([1.0] * 8 + [0.5, 0.0])
    fam = np.array([0] * 8 + [1, 0])
    G, h, yy, n = J.T @ J, J.T @ y, float(y @ y), len(y)
    s2, lam2, settled = evidence_fixed_point(
        G, h, yy, n, v0, fam, np.ones(2), 1.0, estimate_factors=True, sigma_known=None, sigma_floor=1e-12
    )
    assert settled
    got = marginal_factors(G, h, yy, n, v0, fam, lam2, s2)
    grid = np.linspace(np.log(FACTOR_BOUNDS[0]), np.log(FACTOR_BOUNDS[1]), 801)
    for f in range(2):
        lw = []
        for g in grid:
            theta = np.concatenate([[0.5 * np.log(s2)], 0.5 * np.log(lam2)])
            theta[1 + f] = g
            lw.append(-0.5 * neg_log_evidence(theta, G, h, yy, n, v0, fam, None)[0] - 0.5 * (g / HYPER_LOG_STD) ** 2)
        w = np.exp(np.array(lw) - max(lw))
        assert got[f] == pytest.approx(np.sum(w * np.exp(2 * grid)) / np.sum(w), rel=1e-2)
        assert got[f] > lam2[f]  # the mean of the factor lies above its maximum: the evidence's long tail


def _coverage(lam, draws=300):
    inside = []
    for seed in range(draws):
        J, y, z = _linear(seed, lam=lam)
        k = J.shape[1]
        state = PriorState(
            mode="estimated", mean=np.zeros(k), tau=np.ones(k), families=("length",) * k, factors={"length": 1.0}
        )
        out = estimate(
            state, J, y, range(k), np.ones(k), [f"p{i}" for i in range(k)], sigma_known=None, sigma_floor=1e-12
        )
        lam2, s2 = np.array([out.factors["length"] ** 2]), out.sigma**2
        post = _posterior(J.T @ J, J.T @ y, float(y @ y), np.ones(k), np.zeros(k, dtype=np.intp), lam2, s2)
        std = np.sqrt(np.diag(np.linalg.inv(J.T @ J / s2 + np.diag(post.prec))))
        inside.append(np.abs(post.m - z) <= 1.96 * std)
    return float(np.mean(inside))


@pytest.mark.slow
def test_posterior_covers_where_the_truth_is_drawn_from_the_prior():
    """A known answer: eight parameters whose data determine them from 60 times better than the prior to
    not at all, the truth drawn from N(0, 0.3^2) (errors a third of the scales), the noise level estimated.
    The posterior's 95 % intervals cover 90-97 % (100 draws; with the factor's maximum in place of its
    mean they cover 82 %)."""
    assert 0.90 <= _coverage(0.3, draws=100) <= 0.97


@pytest.mark.study
@pytest.mark.parametrize("lam", [0.3, 2.0, 10.0])
def test_posterior_covers_at_every_size_of_the_errors(lam):
    """The same over 300 draws at errors of 0.3, 2 and 10 times the scales: 91-97 % (measured 92.2, 93.6 and
    94.1 %; with the factor's maximum 82.0, 92.4 and 94.1 %)."""
    assert 0.91 <= _coverage(lam) <= 0.97


@pytest.fixture(scope="module")
def paper():
    path = resolve_model_path("paper-arm")
    nominal, truth = load_model(path), load_as_built(path)
    sim = Simulator(truth)
    recorded = sim.run(SineTrajectory.paper(nominal.n_joints), DURATION_S, SAMPLE_DT_S)
    held = sim.run(heldout_trajectory(nominal.n_joints), DURATION_S, SAMPLE_DT_S)
    return nominal, truth, recorded, held, select_from_trajectory(nominal, recorded, 14)


def _held_rms(model, held):
    p = forward_kinematics(model, held.q)[:, :3, 3]
    return float(np.sqrt(np.mean(np.sum((p - held.position) ** 2, axis=1))))


def _paper_study(paper, seeds):
    nominal, truth, recorded, held, picks = paper
    idx = [nominal.parameter_index(n) for n in nominal.parameter_names if n.startswith("d")]
    err, ratio, sign = [], [], []
    for seed in range(seeds):
        data = recorded.with_noise(5e-5, seed=1000 + seed).subset(picks)
        res, off = identify(nominal, data, "d*", use_orientation=False), identify(nominal, data, "d*", prior="off")
        err.append(_held_rms(res.calibrated_model(nominal), held))
        ratio.append(err[-1] / predicted_model_rms(nominal, res, held.q))
        # the weakest direction: the largest-variance axis of the least-squares fit's covariance
        w = np.linalg.eigh(off.covariance)[1][:, -1]
        sign.append(
            np.sign(w @ (off.identified - nominal.parameters[idx]))
            == np.sign(w @ (truth.parameters - nominal.parameters)[idx])
        )
    return np.array(err), np.array(ratio), np.array(sign), _held_rms(nominal, held)


@pytest.mark.slow
def test_paper_case_predicts_its_error_and_fails_only_where_the_data_point_the_wrong_way(paper):
    """Paper case, 20 seeds: the median of actual over predicted held-out error lies in [0.67, 1.5] (1.42;
    the seeds scatter from 0.06 to 2.6, and the median is near the band's top: 1.62 over the first 12,
    1.46 over 50), and every seed whose calibrated model is not better than the nominal one is a seed
    whose least-squares estimate lies on the wrong side of nominal along the weakest direction (2.8 mm of
    noise there, the truth 3.0 mm along it): no estimator that follows the data can be right there."""
    err, ratio, sign, nominal = _paper_study(paper, 20)
    assert 0.67 <= np.median(ratio) <= 1.5
    assert np.all(sign[err >= nominal] == False)  # noqa: E712


@pytest.mark.study
def test_paper_case_over_fifty_seeds(paper):
    """The issue's figures over 50 seeds: actual/predicted median within [0.67, 1.5] (1.46), the median
    error 1.41 mm (nominal 2.06 mm), 44 of 50 better than nominal; the 6 others are the 6 seeds whose data
    point the wrong way along the weakest direction."""
    err, ratio, sign, nominal = _paper_study(paper, 50)
    assert 0.67 <= np.median(ratio) <= 1.5
    assert np.median(err) <= 1.45e-3
    assert np.sum(err < nominal) >= 44
    assert np.all(sign[err >= nominal] == False)  # noqa: E712

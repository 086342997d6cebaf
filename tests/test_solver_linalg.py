"""The factorisations under identify (issue 19.2: fewer and cheaper LAPACK calls): each checked against the
plain numpy or SVD computation it replaced, on small random problems (cheap: no kinematics)."""

from __future__ import annotations

import numpy as np
import pytest

from robotcal.identification._identifiability import _combinations, _pivots, analyze_jacobian, triangle
from robotcal.identification._prior import evidence_fixed_point, marginal_factors, neg_log_evidence
from robotcal.identification._steps import least_squares


@pytest.mark.parametrize("m", [6, 60, 3000])
@pytest.mark.parametrize("with_rows", [False, True])
def test_least_squares_equals_the_svd_solution(m, with_rows):
    """The triangle then gelsy gives numpy's (gelsd) least-squares solution of the stacked rows to 1e-12."""
    rng = np.random.default_rng(m)
    k = 5
    M, b = rng.normal(size=(m, k)) * np.geomspace(1, 1e-3, k), rng.normal(size=m)
    d, c = rng.uniform(0.1, 2, k), rng.normal(size=k)
    z, rank = least_squares(M, b, 1e-8, (d, c) if with_rows else None)
    S, r = (np.vstack([M, np.diag(d)]), np.concatenate([b, c])) if with_rows else (M, b)
    ref, _, ref_rank, _ = np.linalg.lstsq(S, r, rcond=1e-8)
    assert rank == ref_rank == k
    assert np.max(np.abs(z - ref)) <= 1e-12 * np.max(np.abs(ref))


def test_least_squares_finds_a_dependent_column():
    """A column that is another's multiple lowers the rank, tall or not, as gelsd's singular values say."""
    rng = np.random.default_rng(1)
    for m in (4, 300):
        M = rng.normal(size=(m, 4))
        M[:, 3] = 2 * M[:, 1]
        assert least_squares(M, rng.normal(size=m), 1e-8)[1] == 3 == np.linalg.matrix_rank(M)


def test_triangle_keeps_the_singular_values_and_the_gram_matrix():
    rng = np.random.default_rng(2)
    A = rng.normal(size=(200, 7)) * np.geomspace(1, 1e-4, 7)
    R = triangle(A)
    assert R.shape == (7, 7) and np.allclose(np.tril(R, -1), 0)
    np.testing.assert_allclose(R.T @ R, A.T @ A, rtol=1e-12, atol=1e-12 * np.abs(A.T @ A).max())
    np.testing.assert_allclose(np.linalg.svd(R, compute_uv=False), np.linalg.svd(A, compute_uv=False), rtol=1e-10)


def test_pivots_keep_the_kept_columns_and_order_the_rest_by_what_they_add():
    """Kept columns that clear the floor lead (their singular values returned); of the others, the one that adds
    most beyond their span comes next, and a copy of a kept column comes last."""
    rng = np.random.default_rng(3)
    A = rng.normal(size=(50, 5))
    A[:, 4] = A[:, 0]  # a copy of a kept column: adds nothing
    A[:, 3] = 0.5 * A[:, 2] + 0.01 * rng.normal(size=50)  # adds little
    piv, sv = _pivots(A, np.ones(5), [], 1e-9, keep=[0, 1])
    assert piv[:2].tolist() == [0, 1] and piv[-1] == 4 and piv[2] == 2
    np.testing.assert_allclose(sv, np.linalg.svd(A[:, [0, 1]], compute_uv=False), rtol=1e-12)
    # a kept column the data no longer determine leaves the lead
    piv, sv = _pivots(A, np.ones(5), [], 1e-9, keep=[0, 4])
    assert sv is None and piv[0] in (0, 4) and piv[-1] in (0, 4)


def test_combinations_equal_the_least_squares_coefficients():
    """What each base parameter absorbs of a held one, by the base columns' QR, equals lstsq's to 1e-12."""
    rng = np.random.default_rng(4)
    A = rng.normal(size=(40, 4))
    A[:, 3] = 0.7 * A[:, 0] - 0.2 * A[:, 2]
    names, scales = ["a", "b", "c", "d"], np.array([1.0, 2.0, 1.0, 4.0])
    combos = _combinations(A, names, scales, [0, 1, 2], [3])
    X = np.linalg.lstsq(A[:, :3], A[:, 3:], rcond=None)[0][:, 0]
    assert set(combos) == {"a", "c"}  # b absorbs nothing (below the tolerance)
    assert combos["a"]["d"] == pytest.approx(X[0] * 1.0 / 4.0, rel=1e-12)
    assert combos["c"]["d"] == pytest.approx(X[2] * 1.0 / 4.0, rel=1e-12)
    report = analyze_jacobian(A, names, np.ones(4), 40)
    assert report.rank == 3 and report.unidentifiable == ["d"]


def _problem(seed: int, n: int = 60, k: int = 6):
    rng = np.random.default_rng(seed)
    J = rng.normal(size=(n, k)) * np.geomspace(3, 0.02, k)
    y = J @ rng.normal(0, 0.7, k) + rng.normal(0, 1.0, n)
    return J.T @ J, J.T @ y, float(y @ y), n, np.ones(k), np.array([0, 1, 0, 1, 0, 1], dtype=np.intp)


def test_the_evidence_fixed_point_is_stationary():
    """At the fixed point the exact gradient of -2 log evidence (neg_log_evidence) vanishes."""
    G, h, yy, n, v0, fam = _problem(5)
    s2, lam2, settled = evidence_fixed_point(
        G, h, yy, n, v0, fam, np.ones(2), 1.0, estimate_factors=True, sigma_known=None, sigma_floor=1e-9
    )
    assert settled
    theta = np.concatenate([[0.5 * np.log(s2)], 0.5 * np.log(lam2)])
    _, grad = neg_log_evidence(theta, G, h, yy, n, v0, fam, None)
    assert np.max(np.abs(grad)) < 1e-4 * n


def test_marginal_factors_on_the_family_directions_equal_a_direct_quadrature():
    """The grid evaluated on each family's k_f directions equals the exact evidence summed on the same grid."""
    G, h, yy, n, v0, fam = _problem(6)
    s2, lam2, _ = evidence_fixed_point(
        G, h, yy, n, v0, fam, np.ones(2), 1.0, estimate_factors=True, sigma_known=None, sigma_floor=1e-9
    )
    got = marginal_factors(G, h, yy, n, v0, fam, lam2, s2)
    grid = np.arange(np.log(1e-3), np.log(1e3) + 1e-9, 0.05)
    for f in range(2):
        lw = []
        for g in grid:
            t = 0.5 * np.log(lam2)
            t[f] = g
            lw.append(
                -0.5 * neg_log_evidence(np.concatenate([[0.5 * np.log(s2)], t]), G, h, yy, n, v0, fam, s2**0.5)[0]
            )
        lw = np.array(lw) - 0.5 * (grid / np.log(10.0)) ** 2
        w = np.exp(lw - lw.max())
        assert got[f] == pytest.approx(np.sum(w * np.exp(2 * grid)) / np.sum(w), rel=1e-6)


def test_a_fit_of_nothing_identifiable_holds_everything():
    """Only parameters no poses determine (the tool's rotation, for points at the tool's origin): the base set
    is empty, the fit converges at once with every parameter held and says so (the branch point raised a
    ValueError from the empty least-squares step)."""
    import robotcal

    model = robotcal.load_builtin("ur5e")
    q = np.random.default_rng(0).uniform(-2, 2, (20, model.n_joints))
    data = robotcal.Measurements(q, robotcal.forward_kinematics(model, q)[:, :3, 3]).with_noise(1e-5, seed=1)
    result = robotcal.identify(model, data, "tool_rx,tool_ry")
    assert result.status == "converged" and result.names == []
    assert result.unidentifiable == ["tool_rx", "tool_ry"]
    assert any(w.startswith("not identifiable by any poses: tool_rx, tool_ry") for w in result.warnings)
    np.testing.assert_array_equal(result.parameters, model.parameters)

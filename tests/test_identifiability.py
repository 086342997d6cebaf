"""Identifiability: observability indices, rank, base sets and what they absorb."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import measure, perturbed
from robotcal import forward_kinematics, identify, load_builtin
from robotcal.core import IdentifiabilityError
from robotcal.design import candidate_poses
from robotcal.identification import analyze_jacobian, observability_indices


def test_observability_indices_match_hand_computed_values():
    # singular values 3, 2, 1 from 2 poses
    o = observability_indices([1.0, 3.0, 2.0], n_poses=2)
    assert o["O1"] == pytest.approx(6 ** (1 / 3) / np.sqrt(2))
    assert o["O2"] == pytest.approx(1 / 3)
    assert o["O3"] == pytest.approx(1.0)
    assert o["O4"] == pytest.approx(1 / 3)
    assert o["O5"] == pytest.approx(6 / 11)
    assert observability_indices([2.0, 0.0], 3) == {k: 0.0 for k in ("O1", "O2", "O3", "O4", "O5")}


def test_analysis_uses_scaled_columns():
    A = np.array([[3.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
    rep = analyze_jacobian(A, ["a", "b", "c"], np.array([1.0, 1.0, 1.0]), n_poses=2)
    np.testing.assert_allclose(rep.singular_values, [3, 2, 1])
    assert rep.condition_number == pytest.approx(3.0) and rep.rank == 3
    # a parameter 10 times as uncertain moves the point 10 times as much per nominal uncertainty
    rep = analyze_jacobian(A, ["a", "b", "c"], np.array([1.0, 1.0, 10.0]), n_poses=2)
    np.testing.assert_allclose(rep.singular_values, [10, 3, 2])
    assert rep.observability["O3"] == pytest.approx(2.0)


def test_full_paper_arm_calibration_names_what_is_lost_and_reproduces_the_truth():
    """All modified-DH parameters plus base and tool, errors in every one, noise-free."""
    model = load_builtin("paper-arm")
    truth = perturbed(model, np.random.default_rng(0))
    fit_q = candidate_poses(model, 60, seed=1)
    held_q = candidate_poses(model, 300, seed=2)
    res = identify(model, measure(truth, fit_q), "all")
    assert res.converged
    lost = set(res.unidentifiable)
    # structural redundancies of a modified-DH chain with base and tool frames, position data:
    assert {"tool_rx", "tool_ry", "tool_rz"} <= lost  # positions cannot see the tool's rotation
    assert ("theta1" in lost) != ("base_rz" in lost)  # same rotation about the first axis
    assert ("d7" in lost) != ("tool_z" in lost)  # same translation along the last axis
    assert len(res.names) == 31 and len(lost) == 9  # 4 x 7 + 6 - 3 for a 7R arm seen by positions
    assert any("not identifiable by any poses" in w and "held at nominal" in w for w in res.warnings)
    assert res.to_dict()["identifiability"]["unidentifiable"] == res.unidentifiable
    cal = res.calibrated_model(model)
    err = forward_kinematics(cal, held_q)[:, :3, 3] - forward_kinematics(truth, held_q)[:, :3, 3]
    assert np.abs(err).max() < 1e-9


def test_strict_mode_raises_with_the_names():
    model = load_builtin("paper-arm")
    data = measure(model, candidate_poses(model, 30, seed=3))
    with pytest.raises(IdentifiabilityError, match="tool_rx"):
        identify(model, data, "all", unidentifiable="error")


def test_combinations_describe_what_base_parameters_absorb():
    model = load_builtin("paper-arm")
    data = measure(model, candidate_poses(model, 30, seed=4))
    res = identify(model, data, "d1 base_z d7 tool")
    combos = res.identifiability.combinations
    kept1 = "d1" if "d1" in res.names else "base_z"
    kept7 = "d7" if "d7" in res.names else "tool_z"
    assert abs(next(iter(combos[kept1].values())) - 1.0) < 1e-9
    assert abs(next(iter(combos[kept7].values())) - 1.0) < 1e-9


def test_the_base_set_so_far_stays_while_the_data_determine_it():
    """Columns the data cannot tell apart: ``keep`` (the set of the round before) decides which one is
    held, not the rounding of their norms; a kept column the data no longer determine leaves."""
    rng = np.random.default_rng(3)
    a, b = rng.standard_normal((2, 8))
    A = np.stack([a, b, b * (1 + 1e-3), a + b], axis=1)  # c is b, a bit longer; d is a + b
    names = ["a", "b", "c", "d"]
    rep = analyze_jacobian(A, names, np.ones(4), 8)
    assert rep.base == ["a", "c"]  # the longest of the equal directions, by pivoting
    kept = analyze_jacobian(A, names, np.ones(4), 8, keep=["b", "d"])
    assert kept.rank == 2 and kept.base == ["b", "d"] and kept.unidentifiable == ["a", "c"]
    # what the kept ones absorb: c = 1.001 b and a = d - b
    assert kept.combinations["b"]["c"] == pytest.approx(1.001, rel=1e-9)
    assert kept.combinations["d"]["a"] == pytest.approx(1.0) and kept.combinations["b"]["a"] == pytest.approx(-1.0)
    # b and c both kept: they are one direction, so only the first in pivoted order stays, with d
    both = analyze_jacobian(A, names, np.ones(4), 8, keep=["b", "c", "d"])
    assert both.rank == 2 and len(both.base) == 2 and "d" in both.base


def test_the_analysis_on_the_triangle_matches_the_full_jacobian():
    # analyze_jacobian works on the R of one QR of the scaled Jacobian: the figures must be the full matrix's
    rng = np.random.default_rng(7)
    A = rng.normal(size=(300, 6))
    A = np.column_stack([A, 0.1 * A[:, 0] - 0.2 * A[:, 3]])  # the last column: a (short) combination of two others
    scales = np.array([1e-3, 1e-3, 1e-3, 2e-3, 1e-3, 1e-3, 1e-3])
    names = [f"p{i}" for i in range(7)]
    rep = analyze_jacobian(A, names, scales, 100)
    s = np.linalg.svd(A * scales, compute_uv=False)
    np.testing.assert_allclose(rep.singular_values, s, rtol=1e-12, atol=1e-15 * s[0])
    assert rep.n_equations == 300 and rep.rank == 6 and rep.unidentifiable == ["p6"]
    # p6's column is 0.1 p0's - 0.2 p3's in SI, so p0 and p3 absorb it with those coefficients
    assert rep.combinations["p0"] == pytest.approx({"p6": 0.1}, rel=1e-10)
    assert rep.combinations["p3"] == pytest.approx({"p6": -0.2}, rel=1e-10)
    sb = np.linalg.svd((A * scales)[:, :6], compute_uv=False)
    assert rep.condition_number == pytest.approx(sb[0] / sb[-1], rel=1e-12)
    assert rep.observability == pytest.approx(observability_indices(sb, 100), rel=1e-12)

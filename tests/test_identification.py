"""Gauss-Newton identification: recovery of simulated truth, status, and ill-posed problems."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import random_model
from robotcal import Measurements, forward_kinematics, identify, load_builtin, load_builtin_as_built
from robotcal.core import DataError, IdentifiabilityError, ParameterError
from robotcal.identification import analyze_jacobian
from robotcal.params import select_parameters


def _measure(truth, q):
    return Measurements(q, forward_kinematics(truth, q)[:, :3, 3])


def test_select_parameters_by_name_and_pattern():
    m = load_builtin("paper-arm")
    names = lambda spec: [m.parameter_names[i] for i in select_parameters(m, spec)]  # noqa: E731
    assert names("d*") == [f"d{i}" for i in range(1, 8)]
    assert names("d3, alpha2") == ["alpha2", "d3"]  # model order
    assert names(["a[1-2]", "a1"]) == ["a1", "a2"]
    with pytest.raises(ParameterError, match="'d9'"):
        select_parameters(m, "d9")
    with pytest.raises(ParameterError, match="'foo\\*'"):
        select_parameters(m, "foo*")


def test_recovers_all_dh_parameters_of_a_random_arm():
    """Non-linear case: theta, a, alpha enter through sines and cosines; GN converges fast."""
    rng = np.random.default_rng(3)
    model = random_model(rng, 6, "mdh")
    phi_true = model.parameters.copy()
    sel = select_parameters(model, "theta2 theta3 theta4 theta5 d2 d3 d4 d5 a2 a3 a4 a5 alpha2 alpha3 alpha4 alpha5")
    phi_true[sel] += rng.normal(0, [0.002 if model.parameter_units[i] == "rad" else 0.002 for i in sel])
    truth = model.with_parameters(phi_true)
    q = rng.uniform(-np.pi, np.pi, size=(60, 6))
    res = identify(model, _measure(truth, q), [model.parameter_names[i] for i in sel])
    assert res.converged and res.iterations <= 10
    np.testing.assert_allclose(res.identified, phi_true[sel], atol=1e-10)
    assert res.rms_residual < 1e-12
    # quadratic convergence: each step far smaller than the one before
    steps = [h.step_norm for h in res.history]
    assert steps[1] < 0.05 * steps[0] and steps[2] < 0.05 * steps[1]


def test_paper_arm_d_recovered_from_simulated_truth():
    design, truth = load_builtin("paper-arm"), load_builtin_as_built("paper-arm")
    rng = np.random.default_rng(0)
    q = rng.uniform(-1.5, 1.5, size=(14, 7))
    res = identify(design, _measure(truth, q), "d*")
    np.testing.assert_allclose(res.identified, [0.0028, 0.0002, 0.3636, 0.0015, 0.2650, 0.0015, 0.0005], atol=1e-12)
    np.testing.assert_allclose(res.initial, [0, 0, 0.3605, 0, 0.265, 0, 0])
    assert res.status == "converged"
    assert res.singular_values.shape == (7,) and np.all(res.singular_values > 0)
    d = res.to_dict()
    assert [p["name"] for p in d["parameters"]] == [f"d{i}" for i in range(1, 8)]
    assert d["status"] == "converged" and d["iterations"] == res.iterations


@pytest.mark.study  # a multi-seed study (200 fits): make test-studies
def test_standard_errors_match_scatter_over_noise():
    """The reported std is what repeated noisy fits actually scatter by (here within 25 %)."""
    design, truth = load_builtin("paper-arm"), load_builtin_as_built("paper-arm")
    rng = np.random.default_rng(1)
    q = rng.uniform(-1.5, 1.5, size=(30, 7))
    clean = _measure(truth, q)
    fits, stds = [], []
    for seed in range(200):
        r = identify(design, clean.with_noise(1e-4, seed=seed), "d*")
        fits.append(r.identified)
        stds.append(r.std)
    ratio = np.std(fits, axis=0) / np.mean(stds, axis=0)
    assert np.all((ratio > 0.75) & (ratio < 1.25)), ratio


def test_max_iterations_status_is_explicit():
    rng = np.random.default_rng(4)
    model = random_model(rng, 4, "dh")
    truth = model.with_parameters({"alpha2": model.joints[1].alpha + 0.05, "a3": model.joints[2].a + 0.01})
    q = rng.uniform(-3, 3, size=(20, 4))
    res = identify(model, _measure(truth, q), "alpha2 a3", max_iterations=1)
    assert res.status == "max_iterations" and not res.converged
    assert "1 iterations" in res.message
    assert np.all(np.isfinite(res.identified))


@pytest.mark.slow
def test_far_starts_have_explicit_status_and_both_solvers_are_robust():
    rng = np.random.default_rng(6)
    model = random_model(rng, 4, "mdh")
    q = rng.uniform(-3, 3, size=(20, 4))
    data = _measure(model, q)
    names = "theta2 theta3 theta4 d2 d3 a2 a3 a4 alpha2 alpha3 alpha4"
    sel = select_parameters(model, names)
    reached = {"gn": 0, "lm": 0}
    statuses = {"gn": set(), "lm": set()}
    for seed in range(20):
        far = model.parameters.copy()
        far[sel] += np.random.default_rng(seed).normal(0, 1.0, len(sel))  # a metre and a radian off
        for method in ("gn", "lm"):
            res = identify(model, data, names, initial=far, method=method, max_iterations=100)
            statuses[method].add(res.status)
            assert np.all(np.isfinite(res.identified)) and np.all(np.isfinite(res.std))
            assert res.status in {"converged", "max_iterations", "stalled", "diverged", "singular"} and res.message
            if res.status == "converged":
                # converged means at the truth here: noise-free data, no local minimum reached
                assert res.rms_residual < 1e-9, res.message
                reached[method] += 1
            else:
                # every other exit returns the best iterate, not the last one, and says so
                assert res.rms_residual <= min(h.rms_residual for h in res.history) + 1e-12
                assert "best" in res.message
    # Gauss-Newton backtracks along its step, so neither solver blows up from these starts
    assert not (statuses["gn"] | statuses["lm"]) & {"diverged", "singular"}, statuses
    assert reached["lm"] >= 18 and reached["gn"] >= 18, reached


def test_levenberg_marquardt_never_raises_the_cost():
    rng = np.random.default_rng(6)
    model = random_model(rng, 4, "mdh")
    q = rng.uniform(-3, 3, size=(20, 4))
    far = model.parameters.copy()
    sel = select_parameters(model, "theta2 a3 alpha3")
    far[sel] += 0.5
    res = identify(model, _measure(model, q), "theta2 a3 alpha3", initial=far, method="levenberg-marquardt")
    costs = [h.cost for h in res.history]
    assert all(b <= a for a, b in zip(costs, costs[1:]))
    assert res.converged and res.rms_residual < 1e-10


def test_fewer_equations_than_parameters():
    model = load_builtin("paper-arm")
    data = _measure(model, np.array([[0.5] * 7, [0.6] * 7]))
    with pytest.raises(DataError, match="6 equations, not more than the 6 parameters they can determine"):
        identify(model, data, "d*")


def test_fewer_equations_than_asked_fits_what_the_data_determine():
    """Equations are counted against the base set: 10 poses (30 equations) for the 38 parameters of a UR5e's
    ``all``, of which points determine 25, fit those (noise-free, to rounding) and hold the rest, said so."""
    model = load_builtin("ur5e")
    truth = model.with_parameters({"d2": model.joints[1].d + 1e-3, "a3": model.joints[2].a + 1e-3})
    q = np.random.default_rng(3).uniform(-1, 1, size=(10, 6))
    res = identify(model, _measure(truth, q), "all")
    assert len(res.names) + len(res.unidentifiable) > 30 > len(res.names)
    assert res.converged and res.rms_residual < 1e-12


def test_singular_problem_names_the_parameters():
    model = load_builtin("paper-arm")
    rng = np.random.default_rng(2)
    data = _measure(model, rng.uniform(-1, 1, size=(20, 7)))
    # d1 translates along the fixed axis z1, exactly like base_z: one of them is redundant
    with pytest.raises(IdentifiabilityError, match="not identifiable: (d1|base_z)"):
        identify(model, data, "d1 base_z", unidentifiable="error")
    # by default the base set is solved and the held parameter named
    res = identify(model, data, "d1 base_z")
    assert len(res.names) == 1 and res.unidentifiable in (["d1"], ["base_z"])
    assert any("not identifiable by any poses: " in w and "d1 + 1 base_z" in w for w in res.warnings)


def test_identical_poses_are_an_error():
    model = load_builtin("paper-arm")
    same = _measure(model, np.tile(np.random.default_rng(2).uniform(-1, 1, 7), (10, 1)))
    with pytest.raises(DataError, match="all 10 poses have the same joint values"):
        identify(model, same, "d*")


def test_frames_need_three_poses():
    model = load_builtin("paper-arm")
    data = _measure(model, np.random.default_rng(3).uniform(-1, 1, size=(2, 7)))
    with pytest.raises(DataError, match="base frame needs at least 3 poses, got 2"):
        identify(model, data, "base_x")
    with pytest.raises(DataError, match="tool frame needs at least 3 poses"):
        identify(model, data, "tool")


def test_analyze_jacobian_rank_and_base_set():
    A = np.array([[1.0, 2.0, 0.0], [0.0, 0.0, 1.0], [1.0, 2.0, 1.0], [2.0, 4.0, 0.0]])
    rep = analyze_jacobian(A, ["p", "q", "r"], np.ones(3), n_poses=4)
    assert rep.rank == 2 and len(rep.unidentifiable) == 1
    kept = [n for n in ("p", "q") if n in rep.base][0]
    lost = rep.unidentifiable[0]
    # the kept one absorbs the lost one: column q = 2 column p
    assert rep.combinations[kept][lost] == pytest.approx(2.0 if kept == "p" else 0.5)
    assert analyze_jacobian(np.eye(3), ["a", "b", "c"], np.ones(3), 1).unidentifiable == []

"""Gauss-Newton identification: recovery of simulated truth, status, and ill-posed problems."""

from __future__ import annotations

import numpy as np
import pytest

from robotcal import Measurements, forward_kinematics, identify, load_builtin, load_builtin_as_built
from robotcal.errors import DataError, IdentifiabilityError, ParameterError
from robotcal.identification import unidentifiable_parameters
from robotcal.parameters import select_parameters

from conftest import random_model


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


def test_diverging_start_is_reported_not_nan():
    rng = np.random.default_rng(6)
    model = random_model(rng, 4, "mdh")
    q = rng.uniform(-3, 3, size=(20, 4))
    data = _measure(model, q)
    names = "theta2 theta3 theta4 d2 d3 a2 a3 a4 alpha2 alpha3 alpha4"
    far = model.parameters.copy()
    far[:16] += np.random.default_rng(1).normal(0, 2.0, 16)  # metres and radians off: hopeless
    res = identify(model, data, names, initial=far, max_iterations=30)
    assert res.status == "diverged" and "too far" in res.message
    assert np.all(np.isfinite(res.identified)) and np.all(np.isfinite(res.std))
    # the best iterate is returned, not the blown-up one
    assert res.rms_residual <= min(h.rms_residual for h in res.history) + 1e-12
    far0 = model.parameters.copy()
    far0[:16] += np.random.default_rng(0).normal(0, 2.0, 16)
    res0 = identify(model, data, names, initial=far0, max_iterations=30)
    assert res0.status == "max_iterations" and res0.rms_residual > 1e-3


def test_fewer_equations_than_parameters():
    model = load_builtin("paper-arm")
    data = _measure(model, np.full((2, 7), 0.5))
    with pytest.raises(DataError, match="6 equations, fewer than the 7"):
        identify(model, data, "d*")


def test_singular_problem_names_the_parameters():
    model = load_builtin("paper-arm")
    rng = np.random.default_rng(2)
    data = _measure(model, rng.uniform(-1, 1, size=(20, 7)))
    # d1 translates along the fixed axis z1, exactly like base_z: one of them is redundant
    with pytest.raises(IdentifiabilityError, match="not identifiable: (d1|base_z)"):
        identify(model, data, "d1 base_z")
    # identical poses cannot separate the d's
    same = _measure(model, np.tile(rng.uniform(-1, 1, 7), (10, 1)))
    with pytest.raises(IdentifiabilityError, match="determine only"):
        identify(model, same, "d*")


def test_unidentifiable_parameters_rank():
    A = np.array([[1.0, 2.0, 0.0], [0.0, 0.0, 1.0], [1.0, 2.0, 1.0], [2.0, 4.0, 0.0]])
    rank, lost = unidentifiable_parameters(A, ["p", "q", "r"])
    assert rank == 2 and len(lost) == 1 and lost[0] in ("p", "q")
    assert unidentifiable_parameters(np.eye(3), ["a", "b", "c"]) == (3, [])

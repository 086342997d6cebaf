"""Batched multi-robot calibration: the stacked kinematics equal the chain's, one robot at a time, and
``identify_batch`` equals ``identify`` of each robot alone."""

from __future__ import annotations

import numpy as np
import pytest

from robotcal import identify, load_builtin
from robotcal.core import DataError
from robotcal.identification import identify_batch
from robotcal.kinematics import candidate_poses, parameter_jacobian, stacked_positions
from robotcal.measure import Measurements
from robotcal.params import ParameterSpace, select_parameters
from robotcal.simulation import as_built_values


def _robots(model, R: int, N: int, noise: float, seed: int = 5, names=None):
    """R as-built robots (1 mm / 1 mrad errors in ``names``, default all), each measured at its own N random poses."""
    rng = np.random.default_rng(seed)
    q = np.stack([candidate_poses(model, N, seed=seed + i) for i in range(R)])
    truth = np.stack([model.with_parameters(as_built_values(model, rng, names=names)).parameters for _ in range(R)])
    p, _ = stacked_positions(model, q, truth)
    return q, p + rng.normal(0.0, noise, p.shape), truth


@pytest.mark.slow
@pytest.mark.parametrize("name", ["paper-arm", "ur5e", "kuka-iiwa14"])
def test_stacked_positions_equal_the_chain(chain, name):
    """Every robot's positions and position Jacobian columns equal parameter_jacobian's at its own vector."""
    for model in (chain, load_builtin(name)):
        rng = np.random.default_rng(2)
        R, N = 3, 6
        q = np.stack([candidate_poses(model, N, seed=i) for i in range(R)])
        moved = [i for i, n in enumerate(model.parameter_names) if not n.startswith(("gain", "mimic"))]
        params = np.tile(model.parameters, (R, 1))
        params[:, moved] += rng.normal(0.0, 1e-2, (R, len(moved)))
        p, J = stacked_positions(model, q, params, moved)
        assert J is not None and J.shape == (R, N, 3, len(moved))
        for r in range(R):
            T, Jr = parameter_jacobian(model, q[r], params[r])
            np.testing.assert_allclose(p[r], T[:, :3, 3], rtol=0, atol=1e-13)
            np.testing.assert_allclose(J[r], Jr[:, :3, moved], rtol=0, atol=1e-13)


def test_stacked_positions_refuse_what_they_cannot_stack():
    model = load_builtin("paper-arm")
    q = np.zeros((2, 3, 7))
    params = np.tile(model.parameters, (2, 1))
    with pytest.raises(DataError, match="gain1"):
        stacked_positions(model, q, params, [model.parameter_index("gain1")])
    params[1, model.parameter_index("gain2")] = 1e-4
    with pytest.raises(DataError, match="differ in gain2"):
        stacked_positions(model, q, params)
    with pytest.raises(DataError, match=r"q= has shape \(2, 3, 6\)"):
        stacked_positions(model, q[:, :, :6], params)


@pytest.mark.slow
@pytest.mark.parametrize("selection", ["d*", "d*,a1,a2,a3,a4,a5,a6"])
@pytest.mark.parametrize("prior", ["off", "fixed"])
def test_batch_equals_identify_alone(selection, prior):
    """10 robots of paper-arm at 14 poses (30 with the a's): each equals identify of that robot alone to 1e-10."""
    model = load_builtin("paper-arm")
    N = 14 if selection == "d*" else 30
    space = ParameterSpace.from_model(model)
    names = [space.names[i] for i in select_parameters(space, selection)]
    q, y, truth = _robots(model, 10, N, 2e-5, names=names)
    kw = {"noise_sigma": 2e-5, "param_scales": {"d3": 5e-4}} if prior == "fixed" else {}
    batch = identify_batch(model, q, y, selection, prior=prior, **kw)
    assert set(batch.status) == {"converged"}
    for r in range(len(q)):
        alone = identify(model, Measurements(q[r], y[r]), selection, prior=prior, **kw)
        assert alone.status == "converged" and list(alone.names) == list(batch.names)
        np.testing.assert_allclose(batch.identified[r], alone.identified, rtol=0, atol=1e-10)
        np.testing.assert_allclose(batch.std[r], alone.std, rtol=1e-8)
        assert batch.iterations[r] == alone.iterations
    # the fit recovers the truth within its stated uncertainty (not just agrees with identify)
    idx = [model.parameter_index(n) for n in batch.names]
    z = (batch.identified - truth[:, idx]) / batch.std
    assert np.sqrt(np.mean(z**2)) < 2.0
    assert batch.prior["rule"] == prior


def test_batch_states_and_refuses():
    model = load_builtin("paper-arm")
    q, y, _ = _robots(model, 2, 14, 2e-5)
    with pytest.raises(DataError, match="prior= must be one of 'off', 'fixed'"):
        identify_batch(model, q, y, prior="estimated")
    with pytest.raises(DataError, match="noise_sigma="):
        identify_batch(model, q, y, prior="fixed")
    with pytest.raises(DataError, match="2 poses give 6 equations"):
        identify_batch(model, q[:, :2], y[:, :2])
    with pytest.raises(DataError, match="positions= has shape"):
        identify_batch(model, q, y[:, :5])
    # a selection the nominal poses cannot separate (alpha7 with the thetas) is reported, not solved
    out = identify_batch(model, q, y, "theta*,d*,a*")
    assert set(out.status) == {"unidentifiable"} and np.all(np.isfinite(out.identified))

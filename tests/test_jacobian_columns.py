"""Jacobians of chosen parameter columns (``columns=``): the kinematics, the point and pose models and the fit's
problem compute only the asked columns, and they equal the full Jacobian's, sliced."""

from __future__ import annotations

import numpy as np
import pytest

from robotcal import Measurements, forward_kinematics, identify, load_builtin, load_robot
from robotcal.core import ParameterError
from robotcal.identification import PointModel, PoseModel
from robotcal.identification._problem import Problem, ResidualBlock
from robotcal.kinematics import compile_chain, parameter_jacobian, position_jacobian
from robotcal.kinematics._chain import SEGMENT_POSES
from robotcal.params import ParameterSpace
from test_mimic import ARM


def _chain(name: str):
    model = load_builtin(name)
    return model, compile_chain(model, ParameterSpace.from_model(model))  # with the device frame's block


@pytest.mark.parametrize("name", ["kuka-iiwa14", "ur5e"])
@pytest.mark.parametrize("n", [1, 40, SEGMENT_POSES + 36])  # segments, segments, the walk
def test_columns_equal_the_full_jacobian_sliced(name, n):
    model, chain = _chain(name)
    rng = np.random.default_rng(11)
    q = rng.uniform(-2, 2, (n, model.n_joints))
    phi = chain.parameters + 1e-2 * rng.normal(size=chain.n_params)  # every parameter off nominal, gains too
    P = chain.n_params
    picks = [np.arange(P), rng.permutation(P)[: P // 2], np.array([P - 1, 0, 0, 3]), np.zeros(0, dtype=int)]
    for jac in (position_jacobian, parameter_jacobian):
        T, J = jac(chain, q, phi)
        scale = max(1.0, float(np.max(np.abs(J))))
        for cols in picks:
            T2, J2 = jac(chain, q, phi, columns=cols)
            assert J2.shape == (n, J.shape[1], len(cols))
            assert J2.flags.c_contiguous
            np.testing.assert_array_equal(T2, T)
            np.testing.assert_allclose(J2, J[:, :, cols], rtol=0, atol=1e-13 * scale)


def test_columns_of_a_mimic_chain(tmp_path):
    path = tmp_path / "mimic.urdf"
    path.write_text(ARM)
    model = load_robot(path, tip_link="tool0")
    chain = compile_chain(model)
    assert not chain.plan.direct  # the motion-by-motion walk, and chunks of many poses
    for n in (5, 40):
        q = np.random.default_rng(3).uniform(-1, 1, (n, model.n_joints))
        cols = np.array([2, chain.n_params - 1, 1])
        _, J = parameter_jacobian(chain, q)
        _, J2 = parameter_jacobian(chain, q, columns=cols)
        np.testing.assert_allclose(J2, J[:, :, cols], rtol=0, atol=1e-13)


def test_columns_against_central_differences():
    model, chain = _chain("franka-panda")
    rng = np.random.default_rng(2)
    q = rng.uniform(-2, 2, (4, model.n_joints))
    phi = chain.parameters + 1e-3 * rng.normal(size=chain.n_params)
    cols = rng.permutation(chain.n_params)[:9]
    _, J = position_jacobian(chain, q, phi, columns=cols)
    h = 1e-6
    for j, i in enumerate(cols):
        up, down = phi.copy(), phi.copy()
        up[i] += h
        down[i] -= h
        fd = (forward_kinematics(chain, q, up)[:, :3, 3] - forward_kinematics(chain, q, down)[:, :3, 3]) / (2 * h)
        np.testing.assert_allclose(J[:, :, j], fd, rtol=0, atol=1e-8, err_msg=chain.parameter_names[i])


@pytest.mark.parametrize("bad", [np.array([0, 99]), np.array([-1]), np.array([[0, 1]]), np.array([0.5])])
def test_bad_columns_name_the_argument(bad):
    _, chain = _chain("ur5e")
    with pytest.raises(ParameterError, match="columns="):
        position_jacobian(chain, np.zeros((2, 6)), columns=bad)


class _Whole(PointModel):
    """A point model whose ``jacobian`` has no ``columns=`` (a plug-in written before it): the fit slices."""

    def jacobian(self, model, params, nuisance=()):
        return super().jacobian(model, params, nuisance)


def test_the_problem_asks_the_fitted_columns_and_a_model_without_columns_gets_sliced():
    model = load_builtin("kuka-iiwa14")
    space = ParameterSpace.from_model(model)
    q = np.random.default_rng(5).uniform(-2, 2, (30, model.n_joints))
    data = Measurements(q, forward_kinematics(model, q)[:, :3, 3])
    idx = [int(i) for i in np.random.default_rng(6).permutation(len(space))[:17]]
    phi = space.nominal + 1e-3
    got = {}
    for kind in (PointModel, _Whole):
        block = ResidualBlock(measurement=kind(data), whitener=np.eye(3), nuisance=slice(len(space), len(space)))
        problem = Problem(model, space, (block,))
        got[kind] = problem.residuals(phi, idx)[2]
        _, J = position_jacobian(problem.chain, q, phi)
        np.testing.assert_allclose(got[kind], J[:, :, idx], rtol=0, atol=1e-13)
        sub = idx[:5]  # a subset at the same phi: from the same evaluation
        np.testing.assert_array_equal(problem.residuals(phi, sub)[2], got[kind][:, :, :5])
    np.testing.assert_array_equal(got[PointModel], got[_Whole])


def test_pose_model_columns_and_identify_asks_only_fitted_columns(monkeypatch):
    model = load_builtin("ur5e")
    rng = np.random.default_rng(7)
    q = rng.uniform(-2, 2, (25, model.n_joints))
    T = forward_kinematics(model, q)
    pose = PoseModel(Measurements(q, T[:, :3, 3], orientation=T[:, :3, :3]), (True, True, True, False, True, True))
    chain = compile_chain(model)
    cols = np.array([4, 1, 7])
    r, J, _ = pose.jacobian(chain, None)
    r2, J2, _ = pose.jacobian(chain, None, columns=cols)
    np.testing.assert_array_equal(r2, r)
    np.testing.assert_allclose(J2, J[:, :, cols], rtol=0, atol=1e-13)

    asked: list[int] = []
    jacobian = PointModel.jacobian

    def seen(self, chain, params, nuisance=(), columns=None):
        asked.append(len(chain.parameter_names) if columns is None else len(columns))
        return jacobian(self, chain, params, nuisance, columns)

    monkeypatch.setattr(PointModel, "jacobian", seen)
    truth = model.with_parameters(model.parameters + 1e-3 * rng.normal(size=len(model.parameters)))
    data = Measurements(q, forward_kinematics(truth, q)[:, :3, 3]).with_noise(2e-5, seed=8)
    res = identify(model, data, "d*,a*")
    S = len(compile_chain(model, ParameterSpace.from_model(model)).parameter_names)
    assert res.converged and asked
    # every evaluation asks the same columns: the asked parameters (and the set-up's), not the space's S
    assert len(set(asked)) == 1 and len(res.names) <= asked[0] < S / 2, (asked, len(res.names), S)


def test_many_poses_in_chunks_equal_the_walk(monkeypatch):
    """More poses than a chunk (several chunks, a partial last one): by segments in chunks against the walk."""
    import robotcal.kinematics._poses as poses
    from robotcal.kinematics._chain import _evaluate

    POSE_CHUNK = 512
    monkeypatch.setattr(poses, "POSE_CHUNK", POSE_CHUNK)

    model, chain = _chain("kuka-iiwa14")
    rng = np.random.default_rng(12)
    q = rng.uniform(-2, 2, (2 * POSE_CHUNK + 7, model.n_joints))
    phi = chain.parameters + 1e-2 * rng.normal(size=chain.n_params)
    cols = np.sort(rng.permutation(chain.n_params)[:30])
    plan = chain.plan
    got = [_evaluate(chain, q, phi, param_jac=True, position_only=po, cols=cols) for po in (True, False)]
    object.__setattr__(chain, "plan", None)
    try:
        walked = [_evaluate(chain, q, phi, param_jac=True, position_only=po) for po in (True, False)]
    finally:
        object.__setattr__(chain, "plan", plan)
    for (T, J, _, _), (T0, J0, _, _) in zip(got, walked):
        np.testing.assert_allclose(T, T0, rtol=0, atol=1e-14)
        assert J.flags.c_contiguous and J.shape == (len(q), J0.shape[1], len(cols))
        np.testing.assert_allclose(J, J0[:, :, cols], rtol=0, atol=1e-13 * max(1.0, float(np.max(np.abs(J0)))))

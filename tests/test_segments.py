"""The kinematics by segments (kinematics/_segments.py) against the motion-by-motion walk, finite differences,
and the identification's one evaluation per parameter vector."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import random_model
from robotcal import Measurements, forward_kinematics, identify, load_builtin, load_robot
from robotcal.identification import PointModel
from robotcal.kinematics import compile_chain, joint_jacobian, parameter_jacobian, position_jacobian
from robotcal.kinematics._chain import SEGMENT_POSES, _evaluate
from robotcal.params import ParameterSpace
from test_mimic import ARM


def _both(chain, q, phi, **kw):
    """``_evaluate`` by segments and by the walk (the chain's plan taken away for the second)."""
    plan = chain.plan
    assert plan is not None
    by_segments = _evaluate(chain, q, phi, **kw)
    object.__setattr__(chain, "plan", None)
    try:
        walked = _evaluate(chain, q, phi, **kw)
    finally:
        object.__setattr__(chain, "plan", plan)
    return by_segments, walked


MODELS = [
    ("kuka-iiwa14", None),
    ("ur5e", None),
    ("franka-panda", None),
    ("paper-arm", None),
    ("mdh", dict(convention="mdh", prismatic=(2,))),
    ("dh", dict(convention="dh", prismatic=(1,))),
    ("hayati", dict(convention="mdh", parallel=(2,))),
    ("urdf", dict(convention="urdf", prismatic=(3,))),
]


@pytest.mark.parametrize("name,kw", MODELS, ids=[m[0] for m in MODELS])
@pytest.mark.parametrize("n", [1, 7, SEGMENT_POSES, SEGMENT_POSES + 36])  # the last: the walk, columns at once
def test_segments_equal_the_walk(name, kw, n):
    rng = np.random.default_rng(5)
    model = load_builtin(name) if kw is None else random_model(rng, 6, **kw)
    chain = compile_chain(model, ParameterSpace.from_model(model))  # with the device frame's block
    q = rng.uniform(-2, 2, (n, model.n_joints))
    phi = chain.parameters + 1e-2 * rng.normal(size=chain.n_params)  # every parameter off nominal, gains too
    (T, Jp, Jq, _), (T0, Jp0, Jq0, _) = _both(chain, q, phi, param_jac=True, joint_jac=True)
    scale = np.max(np.abs(T0[:, :3, 3]))
    np.testing.assert_allclose(T, T0, rtol=0, atol=1e-14 * max(scale, 1))
    np.testing.assert_allclose(Jp, Jp0, rtol=0, atol=1e-13 * max(scale, 1))
    np.testing.assert_allclose(Jq, Jq0, rtol=0, atol=1e-13 * max(scale, 1))
    (_, J3, _, _), _ = _both(chain, q, phi, param_jac=True, position_only=True)
    np.testing.assert_allclose(J3, Jp0[:, :3], rtol=0, atol=1e-13 * max(scale, 1))


def test_more_poses_than_a_segment_batch_walk_and_forward_kinematics_stays_by_segments():
    model = load_builtin("kuka-iiwa14")
    chain = compile_chain(model)
    q = np.random.default_rng(1).uniform(-2, 2, (SEGMENT_POSES + 5, model.n_joints))
    phi = chain.parameters + 1e-3
    (T, _, _, _), (T0, _, _, _) = _both(chain, q, phi)
    np.testing.assert_allclose(T, T0, rtol=0, atol=1e-14)
    p, J = position_jacobian(chain, q, phi)
    T6, J6 = parameter_jacobian(chain, q, phi)
    np.testing.assert_array_equal(J, J6[:, :3])
    np.testing.assert_array_equal(p, T6[:, :3, 3])


def test_position_jacobian_against_central_differences():
    model = load_builtin("franka-panda")
    chain = compile_chain(model)
    rng = np.random.default_rng(2)
    q = rng.uniform(-2, 2, (3, model.n_joints))
    phi = chain.parameters + 1e-3 * rng.normal(size=chain.n_params)
    p, J = position_jacobian(chain, q, phi)
    assert J.shape == (3, 3, chain.n_params)
    h = 1e-6
    for i in range(chain.n_params):
        up, down = phi.copy(), phi.copy()
        up[i] += h
        down[i] -= h
        fd = (forward_kinematics(chain, q, up)[:, :3, 3] - forward_kinematics(chain, q, down)[:, :3, 3]) / (2 * h)
        np.testing.assert_allclose(J[:, :, i], fd, rtol=0, atol=1e-8, err_msg=chain.parameter_names[i])
    p1, J1 = position_jacobian(chain, q[0], phi)  # one pose: no leading axis
    np.testing.assert_array_equal(p1, p[0])
    np.testing.assert_array_equal(J1, J[0])


def test_a_mimic_chain_keeps_the_walk_and_its_joint_jacobian_matches_differences(tmp_path):
    path = tmp_path / "mimic.urdf"
    path.write_text(ARM)  # its third joint follows the second
    model = load_robot(path, tip_link="tool0")
    chain = compile_chain(model)
    assert chain.has_mimic and chain.plan is not None and not chain.plan.direct  # its plan: many poses only
    q = np.random.default_rng(3).uniform(-1, 1, (2, model.n_joints))
    _, Jq = joint_jacobian(chain, q)
    h = 1e-6
    for c in range(model.n_joints):
        dq = np.zeros(model.n_joints)
        dq[c] = h
        fd = (forward_kinematics(chain, q + dq)[:, :3, 3] - forward_kinematics(chain, q - dq)[:, :3, 3]) / (2 * h)
        np.testing.assert_allclose(Jq[:, :3, c], fd, rtol=0, atol=1e-8)


def test_identify_evaluates_each_jacobian_once(monkeypatch):
    model = load_builtin("kuka-iiwa14")
    truth = model.with_parameters(model.parameters + 1e-3 * np.random.default_rng(4).normal(size=len(model.parameters)))
    q = np.random.default_rng(5).uniform(-2, 2, (40, model.n_joints))
    data = Measurements(q, forward_kinematics(truth, q)[:, :3, 3]).with_noise(2e-5, seed=6)
    seen: list[bytes] = []
    jacobian = PointModel.jacobian

    def counted(self, chain, params, nuisance=()):
        seen.append(np.asarray(params).tobytes())
        return jacobian(self, chain, params, nuisance)

    monkeypatch.setattr(PointModel, "jacobian", counted)
    res = identify(model, data, "theta*,d*,a*,alpha*")
    assert res.converged
    assert len(seen) == len(set(seen)), "a Jacobian was evaluated twice at the same parameters"
    # the start (its report, its prior and the first step share it), then one per iteration's trial
    assert len(seen) <= res.iterations + len(res.base_set_rounds) + 1, (len(seen), res.iterations)

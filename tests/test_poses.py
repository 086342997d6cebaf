"""Many poses in chunks, pose-minor (kinematics/_poses.py) against the motion-by-motion walk."""

from __future__ import annotations

import threading

import numpy as np
import pytest

import robotcal.kinematics._poses as poses
from conftest import random_model
from robotcal import load_robot
from robotcal.kinematics import compile_chain, forward_kinematics, parameter_jacobian, position_jacobian
from robotcal.kinematics._chain import CHUNK_POSES, SEGMENT_POSES, _evaluate
from robotcal.params import ParameterSpace
from test_mimic import ARM

# Three revolute joints, a fixed elbow offset, a prismatic joint along a tilted axis, a fixed tool flange.
URDF = """<?xml version="1.0"?>
<robot name="fixed-prismatic">
  <link name="base"/><link name="l1"/><link name="l2"/><link name="l2b"/><link name="l3"/><link name="l4"/>
  <link name="tool0"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.3"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0.05 0.2" rpy="0.1 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="elbow" type="fixed"><parent link="l2"/><child link="l2b"/><origin xyz="0.3 0 0.02" rpy="0 0.2 0.1"/>
  </joint>
  <joint name="j3" type="revolute"><parent link="l2b"/><child link="l3"/><origin xyz="0.1 0 0"/>
    <axis xyz="0.6 0 0.8"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="slide" type="prismatic"><parent link="l3"/><child link="l4"/><origin xyz="0.2 0 0" rpy="0 0 0.3"/>
    <axis xyz="0 0.6 0.8"/><limit lower="0" upper="0.3" effort="1" velocity="1"/></joint>
  <joint name="flange" type="fixed"><parent link="l4"/><child link="tool0"/><origin xyz="0.05 0.02 0.1"/></joint>
</robot>
"""


def _models(tmp_path):
    rng = np.random.default_rng(3)
    path, mimic = tmp_path / "fixed-prismatic.urdf", tmp_path / "mimic.urdf"
    path.write_text(URDF)
    mimic.write_text(ARM)  # its third joint follows the second
    return {
        "dh": random_model(rng, 6, convention="dh", prismatic=(1,)),
        "mdh": random_model(rng, 7, convention="mdh", prismatic=(2,)),
        "urdf-fixed-prismatic": load_robot(path, tip_link="tool0"),
        "mimic": load_robot(mimic, tip_link="tool0"),
    }


def _walked(chain, q, phi, **kw):
    plan = chain.plan
    object.__setattr__(chain, "plan", None)
    try:
        return _evaluate(chain, q, phi, **kw)
    finally:
        object.__setattr__(chain, "plan", plan)


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    return _models(tmp_path_factory.mktemp("poses"))


@pytest.mark.parametrize("name", ["dh", "mdh", "urdf-fixed-prismatic", "mimic"])
def test_chunks_equal_the_walk(name, models, monkeypatch):
    monkeypatch.setattr(poses, "POSE_CHUNK", 97)  # several chunks and a shorter last one
    model = models[name]
    chain = compile_chain(model, ParameterSpace.from_model(model))  # the device frame's block too
    assert chain.plan is not None and chain.plan.direct == (name != "mimic")  # a mimic chain: only in chunks
    rng = np.random.default_rng(7)
    n = SEGMENT_POSES + 61
    q = rng.uniform(-1.5, 1.5, (n, model.n_joints))
    if "slide" in model.joint_names:
        q[:, model.joint_names.index("slide")] = rng.uniform(0, 0.3, n)
    phi = chain.parameters + 1e-2 * rng.normal(size=chain.n_params)  # gains and offsets off nominal too
    T0, J0, _, _ = _walked(chain, q, phi, param_jac=True)
    scale = max(1.0, float(np.max(np.abs(J0))))
    cols = np.sort(rng.permutation(chain.n_params)[: chain.n_params // 2])
    for position_only in (True, False):
        for asked in (None, cols):
            T, J, _, _ = _evaluate(chain, q, phi, param_jac=True, position_only=position_only, cols=asked)
            want = J0[:, : 3 if position_only else 6]
            want = want if asked is None else want[:, :, asked]
            assert J.shape == want.shape and J.flags.c_contiguous
            np.testing.assert_allclose(T, T0, rtol=0, atol=1e-14 * scale)
            np.testing.assert_allclose(J, want, rtol=0, atol=1e-13 * scale)
    F = forward_kinematics(chain, q, phi)
    np.testing.assert_allclose(F, _walked(chain, q, phi)[0], rtol=0, atol=1e-14 * scale)


def test_kept_buffers_serve_new_parameters_and_sizes(models):
    """The buffers kept between calls hold nothing of the last call: new parameters, fewer poses, other columns."""
    model = models["mdh"]
    chain = compile_chain(model)
    rng = np.random.default_rng(8)
    for n, step in ((CHUNK_POSES + 1, 1e-2), (2 * SEGMENT_POSES, -3e-2), (CHUNK_POSES + 1, 5e-2)):
        q = rng.uniform(-2, 2, (n, model.n_joints))
        phi = chain.parameters + step
        for cols in (None, np.arange(0, chain.n_params, 3)):
            _, J = position_jacobian(chain, q, phi, columns=cols)
            J0 = _walked(chain, q, phi, param_jac=True, position_only=True)[1]
            np.testing.assert_allclose(J, J0 if cols is None else J0[:, :, cols], rtol=0, atol=1e-13)


def test_threads_share_a_chain_not_its_buffers(models):
    model = models["urdf-fixed-prismatic"]
    chain = compile_chain(model)
    rng = np.random.default_rng(9)
    qs = [rng.uniform(-1, 1, (SEGMENT_POSES + 50 * i, model.n_joints)) for i in range(1, 5)]
    want = [parameter_jacobian(chain, q)[1] for q in qs]
    got: dict[int, np.ndarray] = {}

    def run(i: int) -> None:
        for _ in range(5):
            got[i] = parameter_jacobian(chain, qs[i])[1]

    threads = [threading.Thread(target=run, args=(i,)) for i in range(len(qs))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for i, w in enumerate(want):
        np.testing.assert_array_equal(got[i], w)

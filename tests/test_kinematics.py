"""Forward kinematics and Jacobians against independent constructions."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import random_model
from robotcal import forward_kinematics, joint_jacobian, link_frames, load_builtin, parameter_jacobian
from robotcal.core import DataError, ParameterError


def eq4(theta: float, d: float, a: float, alpha: float) -> np.ndarray:
    """The paper's Eq. 4 (modified DH), written out element by element."""
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -st, 0.0, a],
            [st * ca, ct * ca, -sa, -sa * d],
            [st * sa, ct * sa, ca, ca * d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def standard_dh(theta: float, d: float, a: float, alpha: float) -> np.ndarray:
    """Standard DH: RotZ(theta) TransZ(d) TransX(a) RotX(alpha), written out."""
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def roty(beta: float) -> np.ndarray:
    c, s = np.cos(beta), np.sin(beta)
    return np.array([[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1.0]])


def per_pose_fk(model, q):
    """Straightforward per-pose product of the row matrices (the reference)."""
    out = []
    for qk in q:
        T = np.array(model.base)
        for j, qi in zip(model.joints, qk):
            theta = j.theta + (qi if j.revolute else 0.0)
            d = j.d + (0.0 if j.revolute else qi)
            if j.convention == "urdf":  # origin, then rotation about / translation along the axis line
                a, p = np.array(j.axis), np.array(j.axis_point)
                M = np.eye(4)
                if j.revolute:
                    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
                    M[:3, :3] = np.eye(3) + np.sin(theta) * K + (1 - np.cos(theta)) * K @ K
                    M[:3, 3] = p - M[:3, :3] @ p
                else:
                    M[:3, 3] = a * d
                T = T @ j.origin_matrix @ M
            elif j.beta is None:
                T = T @ (eq4 if j.convention == "mdh" else standard_dh)(theta, d, j.a, j.alpha)
            elif j.convention == "mdh":  # RotX(alpha) TransX(a) RotY(beta) RotZ(theta) TransZ(d)
                T = T @ eq4(0.0, 0.0, j.a, j.alpha) @ roty(j.beta) @ eq4(theta, d, 0.0, 0.0)
            else:  # RotZ(theta) TransZ(d) TransX(a) RotX(alpha) RotY(beta)
                T = T @ standard_dh(theta, d, j.a, j.alpha) @ roty(j.beta)
        out.append(T @ model.tool)
    return np.array(out)


def random_q(model, rng, N):
    lim = model.joint_limits
    return rng.uniform(lim[:, 0], lim[:, 1], size=(N, model.n_joints))


def test_batched_fk_equals_per_pose_product(chain):
    rng = np.random.default_rng(7)
    q = random_q(chain, rng, 200)
    np.testing.assert_allclose(forward_kinematics(chain, q), per_pose_fk(chain, q), atol=1e-14, rtol=0)


def test_paper_arm_matches_eq4_product():
    model = load_builtin("paper-arm")
    q = np.random.default_rng(0).uniform(-2, 2, size=(100, 7))
    np.testing.assert_allclose(forward_kinematics(model, q), per_pose_fk(model, q), atol=1e-14, rtol=0)
    # hanging straight down at q = 0, wrist at d3 + d5 below the shoulder
    np.testing.assert_allclose(forward_kinematics(model, np.zeros(7))[:3, 3], [0, 0, -(0.3605 + 0.265)], atol=1e-15)


def test_single_pose_returns_unbatched(chain):
    q = np.zeros(chain.n_joints)
    assert forward_kinematics(chain, q).shape == (4, 4)
    T, J = parameter_jacobian(chain, q)
    assert T.shape == (4, 4) and J.shape == (6, len(chain.parameter_names))


def test_link_frames_end_with_tool(chain):
    q = random_q(chain, np.random.default_rng(3), 20)
    L = link_frames(chain, q)
    assert L.shape == (20, chain.n_joints, 4, 4)
    np.testing.assert_allclose(L[:, -1] @ chain.tool, forward_kinematics(chain, q), atol=1e-14)


def _vee_log_small(Rp, Rm):
    """Angular increment between two nearby rotations, world frame: vee(Rp Rm^T)."""
    D = Rp @ np.swapaxes(Rm, -1, -2)
    return 0.5 * np.stack(
        [D[..., 2, 1] - D[..., 1, 2], D[..., 0, 2] - D[..., 2, 0], D[..., 1, 0] - D[..., 0, 1]], axis=-1
    )


def _assert_columns_match(J, Jfd, names):
    for c in range(J.shape[-1]):
        a, b = J[..., c], Jfd[..., c]
        err = np.linalg.norm(a - b, axis=-1)
        ref = np.maximum(np.linalg.norm(b, axis=-1), 1e-3)
        rel = (err / ref).max()
        assert rel < 1e-6, f"column {names[c]}: relative error {rel:.2e}"


def test_parameter_jacobian_matches_central_differences(chain):
    rng = np.random.default_rng(11)
    q = random_q(chain, rng, 30)
    # random parameters, including non-zero base and tool corrections
    phi = chain.parameters + rng.normal(0, 0.05, len(chain.parameter_names))
    T, J = parameter_jacobian(chain, q, phi)
    h = 1e-6
    Jfd = np.zeros_like(J)
    for c in range(len(phi)):
        e = np.zeros_like(phi)
        e[c] = h
        Tp, Tm = forward_kinematics(chain, q, phi + e), forward_kinematics(chain, q, phi - e)
        Jfd[:, :3, c] = (Tp[:, :3, 3] - Tm[:, :3, 3]) / (2 * h)
        Jfd[:, 3:, c] = _vee_log_small(Tp[:, :3, :3], Tm[:, :3, :3]) / (2 * h)
    np.testing.assert_allclose(T, forward_kinematics(chain, q, phi), atol=1e-15)
    # position and orientation blocks separately, so an orientation error cannot hide
    _assert_columns_match(J[:, :3], Jfd[:, :3], chain.parameter_names)
    _assert_columns_match(J[:, 3:], Jfd[:, 3:], chain.parameter_names)


def test_joint_jacobian_matches_central_differences(chain):
    rng = np.random.default_rng(12)
    q = random_q(chain, rng, 30)
    T, J = joint_jacobian(chain, q)
    h = 1e-6
    Jfd = np.zeros_like(J)
    for c in range(chain.n_joints):
        e = np.zeros(chain.n_joints)
        e[c] = h
        Tp, Tm = forward_kinematics(chain, q + e), forward_kinematics(chain, q - e)
        Jfd[:, :3, c] = (Tp[:, :3, 3] - Tm[:, :3, 3]) / (2 * h)
        Jfd[:, 3:, c] = _vee_log_small(Tp[:, :3, :3], Tm[:, :3, :3]) / (2 * h)
    _assert_columns_match(J[:, :3], Jfd[:, :3], chain.joint_names)
    _assert_columns_match(J[:, 3:], Jfd[:, 3:], chain.joint_names)
    # a prismatic joint translates along its axis and does not rotate the tool
    for c, j in enumerate(chain.joints):
        if not j.revolute:
            np.testing.assert_allclose(J[:, 3:, c], 0.0, atol=1e-15)
            np.testing.assert_allclose(np.linalg.norm(J[:, :3, c], axis=1), 1.0, atol=1e-12)


def test_joint_offset_column_equals_joint_column(chain):
    """theta_i (revolute) and d_i (prismatic) act exactly like the joint value."""
    q = random_q(chain, np.random.default_rng(5), 10)
    _, Jp = parameter_jacobian(chain, q)
    _, Jq = joint_jacobian(chain, q)
    for i, j in enumerate(chain.joints):
        col = chain.parameter_index(f"{'theta' if j.revolute else 'd'}{i + 1}")
        np.testing.assert_array_equal(Jp[:, :, col], Jq[:, :, i])


def test_with_parameters_folds_base_and_tool_corrections(chain):
    from robotcal.kinematics import compile_chain
    from robotcal.params import ParameterSpace

    rng = np.random.default_rng(9)
    space = ParameterSpace.from_model(chain)  # the robot's vector, then the device frame base_*
    phi = space.nominal + rng.normal(0, 0.05, len(space))
    q = random_q(chain, rng, 50)
    moved = chain.with_parameters(dict(zip(space.names, phi)))  # base_* by name: folded into the base
    expected = forward_kinematics(compile_chain(chain, space), q, phi)
    np.testing.assert_allclose(forward_kinematics(moved, q), expected, atol=1e-14)
    np.testing.assert_array_equal(moved.parameters[-6:], 0.0)  # the tool corrections, folded
    assert not np.allclose(moved.base, chain.base)  # and the frame's
    P = len(chain.parameter_names)
    np.testing.assert_allclose(
        forward_kinematics(chain.with_parameters(phi[:P]), q), forward_kinematics(chain, q, phi[:P]), atol=1e-14
    )


def test_bad_shapes_are_named():
    model = random_model(np.random.default_rng(0), 3)
    with pytest.raises(DataError, match=r"expected \(N, 3\)"):
        forward_kinematics(model, np.zeros((4, 5)))
    with pytest.raises(DataError, match="non-finite"):
        forward_kinematics(model, np.array([[0.0, np.nan, 0.0]]))
    with pytest.raises(ParameterError, match="shape"):
        forward_kinematics(model, np.zeros(3), np.zeros(5))


def test_hayati_rows_are_chosen_for_parallel_axes():
    from robotcal.model import Joint, RobotModel

    def chain(conv, alphas, **kw):
        return RobotModel(
            "h",
            tuple(
                Joint(name=f"j{i}", theta=0.0, d=0.1, a=0.2, alpha=a, convention=conv, **kw)
                for i, a in enumerate(alphas)
            ),
        )

    # modified: row 1's twist is to the base frame, not a joint axis; rows 2.. join two joint axes
    m = chain("mdh", [0.0, np.pi / 2, 0.0, np.pi, 0.01])
    assert [j.beta is not None for j in m.joints] == [False, False, True, True, True]
    # standard: the last row joins the last axis to the flange, not two joint axes
    s = chain("dh", [np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0])
    assert [j.beta is not None for j in s.joints] == [False, True, True, False, False, False]
    assert "beta2" in s.parameter_names and "beta6" not in s.parameter_names
    off = chain("dh", [np.pi / 2, 0.0, 0.0], hayati=False)
    assert all(j.beta is None for j in off.joints)


def test_with_parameters_keeps_the_parameter_layout():
    """A twist moving across the Hayati threshold must not add or drop a beta."""
    from robotcal.model import Joint, RobotModel

    m = RobotModel(
        "h", tuple(Joint(name=f"j{i}", theta=0.0, d=0.1, a=0.2, alpha=a) for i, a in enumerate([0.3, 0.05, 0.0]))
    )
    assert [j.beta is not None for j in m.joints] == [False, False, True]
    moved = m.with_parameters({"alpha2": 0.01, "alpha3": 0.2})
    assert moved.parameter_names == m.parameter_names

"""Row kinds (model/_rows) against closed-form formulas, and the compiled chain (kinematics.compile_chain)."""

from __future__ import annotations

import gc
import weakref
from dataclasses import FrozenInstanceError

import numpy as np
import pytest

from conftest import random_model
from robotcal.core import ParameterError, xyz_rpy_to_matrix
from robotcal.io import model_to_dict
from robotcal.io._yaml import _parse
from robotcal.kinematics import (
    Chain,
    _chain,
    compile_chain,
    forward_kinematics,
    joint_jacobian,
    joint_values,
    link_frames,
    parameter_jacobian,
)
from robotcal.model import ROW_KINDS, Joint, ModifiedDH, OriginAxis, StandardDH
from robotcal.params import Block, ParameterSpace
from test_kinematics import eq4, roty, standard_dh


def _screw(axis: np.ndarray, point: np.ndarray, value: float, revolute: bool) -> np.ndarray:
    """Rotation by ``value`` about (or translation along) the line ``point + t axis`` (Rodrigues)."""
    M = np.eye(4)
    if revolute:
        K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        M[:3, :3] = np.eye(3) + np.sin(value) * K + (1 - np.cos(value)) * K @ K
        M[:3, 3] = point - M[:3, :3] @ point
    else:
        M[:3, 3] = axis * value
    return M


def _random_joint(rng: np.random.Generator, conv: str, revolute: bool, hayati: bool) -> Joint:
    kind = "revolute" if revolute else "prismatic"
    if conv == "urdf":
        axis = rng.normal(size=3)
        return Joint(
            name="u", theta=rng.uniform(-2, 2), d=rng.uniform(-0.2, 0.2), a=0.0, alpha=0.0, type=kind,
            convention="urdf",
            origin=tuple(xyz_rpy_to_matrix(rng.uniform(-0.3, 0.3, 3), rng.uniform(-2, 2, 3)).ravel()),
            axis=tuple(axis / np.linalg.norm(axis)), axis_point=tuple(rng.uniform(-0.1, 0.1, 3)),
        )  # fmt: skip
    beta = rng.uniform(-0.1, 0.1) if hayati else None
    theta, d, a, alpha = rng.uniform(-2, 2), rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), rng.uniform(-3, 3)
    return Joint(name="j", theta=theta, d=d, a=a, alpha=alpha, type=kind, convention=conv, beta=beta)


def _closed_form(j: Joint, q: float) -> np.ndarray:
    """The row's transform from its textbook formula (Craig's Eq. 4, standard DH, URDF origin + axis)."""
    theta = j.theta + (q if j.revolute else 0.0)
    d = j.d + (0.0 if j.revolute else q)
    if j.convention == "urdf":
        return j.origin_matrix @ _screw(
            np.array(j.axis), np.array(j.axis_point), theta if j.revolute else d, j.revolute
        )
    Ry = roty(j.beta) if j.beta is not None else np.eye(4)
    if j.convention == "mdh":
        return eq4(0.0, 0.0, j.a, j.alpha) @ Ry @ eq4(theta, d, 0.0, 0.0)
    return standard_dh(theta, d, j.a, j.alpha) @ Ry


KINDS = [
    (c, r, h) for c in ("mdh", "dh", "urdf") for r in (True, False) for h in (False, True) if not (c == "urdf" and h)
]


@pytest.mark.parametrize("conv,revolute,hayati", KINDS)
def test_row_motions_equal_closed_form(conv, revolute, hayati):
    rng = np.random.default_rng(11)
    for _ in range(5):
        j = _random_joint(rng, conv, revolute, hayati)
        row = j.row
        assert type(row) is ROW_KINDS[conv] and row.convention == j.convention
        assert conv == "urdf" or (row.beta is not None) == hayati
        for q in rng.uniform(-2, 2, 3):
            T = row.transform(q)
            np.testing.assert_allclose(T, _closed_form(j, q), atol=1e-14, rtol=0)
            # the URDF writer's split: pre @ motion(axis through pre's origin) @ post
            pre, post, axis = row.split()
            np.testing.assert_allclose(pre @ _screw(np.array(axis), np.zeros(3), q, revolute) @ post, T, atol=1e-13)
            # the MJCF writer's joint line, in the row's child frame at zero
            ax, point = row.joint_axis()
            np.testing.assert_allclose(row.at_zero() @ _screw(ax, point, q, revolute), T, atol=1e-13)
        np.testing.assert_allclose(row.at_zero(), _closed_form(j, 0.0), atol=1e-14, rtol=0)
        # only the joint's own motion carries the joint value, on its offset field
        moving = [m for m in row.motions if m.joint]
        assert len(moving) == 1 and moving[0].field == ("theta" if revolute else "d")
        assert {m.field for m in row.motions} - {None} == set(row.fields)


def test_row_fields_and_export():
    rng = np.random.default_rng(2)
    mdh = _random_joint(rng, "mdh", True, True)
    assert isinstance(mdh.row, ModifiedDH) and mdh.fields == ("theta", "d", "a", "alpha", "beta")
    dh = _random_joint(rng, "dh", False, False)
    assert isinstance(dh.row, StandardDH) and dh.fields == ("theta", "d", "a", "alpha")
    u = _random_joint(rng, "urdf", False, False)
    assert isinstance(u.row, OriginAxis) and u.fields == ("d", "x", "y", "z", "rx", "ry", "rz")
    deg = 180 / np.pi
    assert mdh.row.export(deg) == {"theta": mdh.theta * deg, "d": mdh.d, "a": mdh.a, "alpha": mdh.alpha * deg}
    assert set(u.row.export(deg)) == {"origin", "axis", "axis_point", "d"} and u.row.export(deg)["d"] == u.d


@pytest.mark.parametrize("conv", ["mdh", "dh", "urdf"])
def test_export_reads_back_to_the_same_kinematics(conv):
    model = random_model(np.random.default_rng(5), 5, conv, (1,), (2,) if conv != "urdf" else ())
    back, _ = _parse(model_to_dict(model), "doc")
    assert [type(j.row) for j in back.joints] == [type(j.row) for j in model.joints]
    assert back.parameter_names == model.parameter_names
    q = np.random.default_rng(6).uniform(-0.5, 0.5, (20, 5))
    np.testing.assert_allclose(forward_kinematics(back, q), forward_kinematics(model, q), atol=1e-12)


def test_compiled_chain_equals_the_functions(chain):
    rng = np.random.default_rng(8)
    q = rng.uniform(-0.5, 0.5, (30, chain.n_joints))
    phi = chain.parameters + rng.normal(0, 1e-3, len(chain.parameter_names))
    c = compile_chain(chain)
    fresh = _chain._compile(chain)  # built again, not the one kept with the model
    assert isinstance(c, Chain) and c is not fresh and c.parameter_names == chain.parameter_names
    for cc in (c, fresh):
        assert np.array_equal(cc.forward_kinematics(q, phi), forward_kinematics(chain, q, phi))
        assert np.array_equal(cc.link_frames(q), link_frames(chain, q))
        assert np.array_equal(cc.joint_values(q, phi), joint_values(chain, q, phi))
        for f in (parameter_jacobian, joint_jacobian):
            a, b = getattr(cc, f.__name__)(q, phi), f(chain, q, phi)
            assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
        assert np.array_equal(forward_kinematics(cc, q[0]), forward_kinematics(chain, q[0]))
    with pytest.raises(FrozenInstanceError):
        c.n_params = 0  # type: ignore[misc]
    with pytest.raises(ValueError):
        c.nominal[0] = 1.0  # read-only


def test_chain_is_compiled_once_per_model_and_dies_with_it(monkeypatch):
    built = []
    real = _chain._compile
    monkeypatch.setattr(_chain, "_compile", lambda m: built.append(m.name) or real(m))
    model = random_model(np.random.default_rng(9), 4, "mdh")
    q = np.zeros((3, 4))
    forward_kinematics(model, q)
    parameter_jacobian(model, q)
    joint_jacobian(model, q)
    link_frames(model, q)
    assert compile_chain(model) is compile_chain(model) and built == ["random-mdh"]
    other = model.with_parameters({"d2": model.parameters[model.parameter_index("d2")] + 0.01})
    assert compile_chain(other) is not compile_chain(model) and len(built) == 2
    # the new model's chain is its own: its frames differ by the changed length
    assert not np.allclose(forward_kinematics(other, q), forward_kinematics(model, q))
    # nothing outside the model holds it (an lru_cache on the model would keep it alive)
    ref = weakref.ref(model)
    del model
    gc.collect()
    assert ref() is None


def test_space_other_than_a_parameter_space_is_refused():
    model = random_model(np.random.default_rng(1), 3, "dh")
    with pytest.raises(ParameterError, match="space="):
        compile_chain(model, space=object())
    other = random_model(np.random.default_rng(2), 4, "dh")
    with pytest.raises(ParameterError, match="must start with the parameters of model"):
        compile_chain(model, space=ParameterSpace.from_model(other))


def test_chain_over_a_space_addresses_its_whole_vector():
    rng = np.random.default_rng(3)
    model = random_model(rng, 5, "mdh")
    plane = Block(name="plane_table", names=("plane_table_u", "plane_table_v", "plane_table_d"),
                  units=("rad", "rad", "m"), scales=np.full(3, 1e-3), nominal=np.array([0.0, 0.0, 0.4]))  # fmt: skip
    space = ParameterSpace.from_model(model).with_blocks(plane)
    chain = compile_chain(model, space)
    own = ParameterSpace.from_model(model)  # the robot, then the set-up's device frame
    assert compile_chain(model, own) is compile_chain(model, own) and compile_chain(model, own) is not compile_chain(
        model
    )
    P = len(model.parameter_names)
    assert [b.name for b in space.blocks] == ["robot", "frame", "plane_table"]
    assert chain.n_params == P + 6 + 3 and chain.parameter_names == space.names
    q = rng.uniform(-1, 1, (7, 5))
    phi = model.parameters + rng.normal(0, 1e-2, P)
    full = np.concatenate([phi, np.zeros(6), [0.01, -0.02, 0.5]])
    T, J = chain.parameter_jacobian(q, full)
    T0, J0 = parameter_jacobian(model, q, phi)
    assert np.array_equal(T, T0) and np.array_equal(J[:, :, :P], J0)
    assert np.all(J[:, :, P + 6 :] == 0.0)  # a plane moves no motion of the arm
    # the device frame's columns: a base translation moves every tool point by itself, x then y then z
    np.testing.assert_allclose(J[:, :3, P : P + 3], np.broadcast_to(model.base[:3, :3], (7, 3, 3)), atol=1e-15)
    moved = full.copy()
    moved[P : P + 6] = [0.01, -0.02, 0.03, 0.001, -0.002, 0.003]
    np.testing.assert_allclose(
        chain.forward_kinematics(q, moved),
        model.with_parameters(dict(zip(space.names[: P + 6], moved))).base
        @ np.linalg.solve(model.base, forward_kinematics(model, q, phi)),
        atol=1e-14,
    )
    np.testing.assert_array_equal(chain.forward_kinematics(q), forward_kinematics(model, q))
    with pytest.raises(ParameterError):
        chain.forward_kinematics(q, phi)  # the space's vector has S entries, not P

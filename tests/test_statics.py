"""Static joint torques tau(q) from the links' inertials: against MuJoCo's ``qfrc_bias`` at zero velocity.

The MuJoCo model is the simulator's (``robotcal.io.build_spec`` of the same description); its
``qfrc_bias`` at rest is the gravity torque per degree of freedom (one per row of the chain, a mimic
follower included), mapped here to the columns of ``q`` by the chain rule, independently of the
module under test: a row's value is ``(1 + gain_c) * multiplier * q_c``.
"""

from __future__ import annotations

import subprocess
import warnings
from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np
import pytest

from conftest import random_model
from robotcal.core import DataError, ModelError
from robotcal.io import build_spec, builtin_models, load_builtin, load_model, load_robot, read_urdf
from robotcal.kinematics import (
    Payload,
    compile_chain,
    gravity_torque_jacobian,
    gravity_torques,
    joint_jacobian,
    joint_values,
)
from robotcal.model import Inertial, RobotModel

HERE = Path(__file__).parent
MIRROR = Path("/work/.mirror")
RTOL = 1e-9

# Public descriptions, read from the fetched mirrors (not part of the project) at a pinned commit.
PUBLIC = {
    "example-robot-data panda.urdf": (
        "Gepetto+example-robot-data",
        "39aa94379908fa743da90b21dc9e1fb8308f746b",
        "robots/panda_description/urdf/panda.urdf",
    ),
    "example-robot-data ur5_robot.urdf": (
        "Gepetto+example-robot-data",
        "39aa94379908fa743da90b21dc9e1fb8308f746b",
        "robots/ur_description/urdf/ur5_robot.urdf",
    ),
    "ros_kortex gen3 7dof.urdf": (
        "Kinovarobotics+ros_kortex",
        "6cd75d45f4d00413d73fe2af96f4d0c7d8f234be",
        "kortex_description/arms/gen3/7dof/urdf/GEN3-7DOF-NOVISION_FOR_URDF_ARM_V12.urdf",
    ),
    "mjctrl iiwa14.xml": ("kevinzakka+mjctrl", "f1c82c257248e2e52b0e6c1beaf23c6a2026e4f2", "kuka_iiwa_14/iiwa14.xml"),
    "mjctrl ur5e.xml": (
        "kevinzakka+mjctrl",
        "f1c82c257248e2e52b0e6c1beaf23c6a2026e4f2",
        "universal_robots_ur5e/ur5e.xml",
    ),
}

_IN = '<inertial><origin xyz="{c}" rpy="0.2 -0.1 0.3"/><mass value="{m}"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial>'

# A heavy arm of our own: a follower joint (multiplier -0.7) inside the chain, a prismatic joint off
# the axes, a tilted revolute axis and a mass on a fixed link (folded into the moving link before it).
MIMIC_URDF = f"""<?xml version="1.0"?>
<robot name="statics-mimic">
  <link name="base"/>
  <link name="l1">{_IN.format(c="0.02 0 0.2", m=120)}</link><link name="l2">{_IN.format(c="0.5 0.03 0", m=80)}</link>
  <link name="l3">{_IN.format(c="0.4 0 0.02", m=40)}</link><link name="cover">{_IN.format(c="0 0.1 0", m=7.5)}</link>
  <link name="l4">{_IN.format(c="0 0 0.1", m=12)}</link><link name="l5">{_IN.format(c="0.01 0 0.05", m=3)}</link>
  <link name="tool0"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.6"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.3 0 0.1" rpy="-1.5707963 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/><origin xyz="1.0 0 0" rpy="0 0.1 0"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/><mimic joint="j2" multiplier="-0.7" offset="0.3"/></joint>
  <joint name="cover_fix" type="fixed"><parent link="l3"/><child link="cover"/><origin xyz="0.1 0 0.05"/></joint>
  <joint name="j4" type="prismatic"><parent link="cover"/><child link="l4"/><origin xyz="0.3 0.02 0"/><axis xyz="0.8 0 0.6"/>
    <limit lower="0" upper="0.4" effort="1" velocity="1"/></joint>
  <joint name="j5" type="revolute"><parent link="l4"/><child link="l5"/><origin xyz="0 0 0.2" rpy="0.3 -0.2 0.1"/>
    <axis xyz="0.6 0 0.8"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="flange" type="fixed"><parent link="l5"/><child link="tool0"/><origin xyz="0.05 0.02 0.15"/></joint>
</robot>
"""


@pytest.fixture(scope="module")
def mimic_arm(tmp_path_factory) -> RobotModel:
    p = tmp_path_factory.mktemp("statics") / "mimic.urdf"
    p.write_text(MIMIC_URDF)
    return read_urdf(p, tip_link="tool0")


def _poses(model: RobotModel, count: int = 25, seed: int = 0) -> np.ndarray:
    lim = model.sampling_limits
    return np.random.default_rng(seed).uniform(lim[:, 0], lim[:, 1], size=(count, model.n_joints))


def _to_columns(model: RobotModel, phi: np.ndarray, per_row: np.ndarray) -> np.ndarray:
    """Per-row generalised forces (N, rows) to the columns of q (N, n), by the chain rule."""
    col = {name: c for c, name in enumerate(model.joint_names)}
    out = np.zeros((per_row.shape[0], model.n_joints))
    for r, j in enumerate(model.joints):
        c = col[j.mimic.joint if j.mimic else j.name]
        mult = phi[model.parameter_index(f"mimic{r + 1}")] if j.mimic else 1.0
        out[:, c] += (1.0 + phi[model.parameter_index(model.gain_names[c])]) * mult * per_row[:, r]
    return out


def _mujoco_torques(
    model: RobotModel,
    q: np.ndarray,
    phi: np.ndarray | None = None,
    *,
    payload: Payload | None = None,
    massless: tuple[int, ...] = (),
    gravity: tuple[float, float, float] | None = None,
) -> np.ndarray:
    """MuJoCo's ``qfrc_bias`` at rest (N, rows) in the columns of q (N, n), for the simulator's model."""
    phi = model.parameters if phi is None else phi
    built = model.with_parameters(phi)
    spec = build_spec(built)
    if gravity is not None:
        spec.option.gravity = list(gravity)
    for r in massless:  # MuJoCo refuses a massless moving body: 1e-12 kg moves tau by ~1e-11 N m
        spec.body(f"link{r + 1}").mass = 1e-12
    if payload is not None:
        tool = np.asarray(built.tool)
        body = spec.body(f"link{len(model.joints)}").add_body(
            name="payload", pos=tool[:3, :3] @ payload.com + tool[:3, 3]
        )
        body.explicitinertial, body.mass = True, payload.mass
        body.ipos, body.fullinertia = [0.0, 0.0, 0.0], [1e-4, 1e-4, 1e-4, 0.0, 0.0, 0.0]
    mj = spec.compile()
    assert mj.nv == len(model.joints)
    data = mujoco.MjData(mj)
    bias = []
    for qpos in np.atleast_2d(joint_values(model, q, phi)):
        data.qpos[:], data.qvel[:] = qpos, 0.0
        mujoco.mj_forward(mj, data)
        bias.append(data.qfrc_bias.copy())
    return _to_columns(model, phi, np.array(bias))


def _assert_close(ours: np.ndarray, ref: np.ndarray) -> None:
    """Agreement to RTOL relative to the largest torque (single components can pass through zero)."""
    scale = np.abs(ref).max()
    assert scale > 0.1, "a reference with no torque would test nothing"
    np.testing.assert_allclose(ours, ref, rtol=0, atol=RTOL * scale)


@pytest.mark.parametrize("name", builtin_models())
def test_builtin_arms_match_mujoco(name):
    model = load_builtin(name)
    q = _poses(model)
    _assert_close(gravity_torques(model, q), _mujoco_torques(model, q))


def test_heavy_arm_with_payload_matches_mujoco():
    model = load_model(HERE / "models" / "kr210-like.yaml")
    q = _poses(model, seed=3)
    load = Payload(150.0, (0.05, -0.02, 0.25))
    tau = gravity_torques(model, q, payload=load)
    _assert_close(tau, _mujoco_torques(model, q, payload=load))
    bare = gravity_torques(model, q)
    assert np.abs(tau - bare).max() > 100.0  # 150 kg at the flange: hundreds of N m on the shoulder
    # the payload's share is its point's Jacobian transposed times its weight
    T, J = joint_jacobian(model, q)
    lever = np.einsum("nij,j->ni", T[:, :3, :3], load.com)
    Jp = J[:, :3] - np.cross(lever[:, :, None], J[:, 3:], axis=1)
    np.testing.assert_allclose(
        tau - bare, -np.einsum("nij,i->nj", Jp, 150.0 * np.array([0, 0, -9.81])), atol=1e-9 * 1e3
    )
    np.testing.assert_array_equal(gravity_torques(model, q, payload=Payload(0.0, (1.0, 2.0, 3.0))), bare)


@pytest.mark.parametrize("label", sorted(PUBLIC))
def test_public_descriptions_match_mujoco(label, tmp_path):
    repo, commit, path = PUBLIC[label]
    git = MIRROR / repo / "repo"
    if not git.is_dir():
        pytest.skip(f"{repo} is not fetched under {MIRROR} (fetched files are not part of the project)")
    text = subprocess.run(["git", "-C", str(git), "show", f"{commit}:{path}"], capture_output=True, check=True).stdout
    f = tmp_path / Path(path).name
    f.write_bytes(text)
    with warnings.catch_warnings(record=True):  # the readers note the chain they chose
        warnings.simplefilter("always")
        model = load_robot(f)
    assert all(j.inertial is not None for j in model.joints)
    q = _poses(model, seed=7)
    load = Payload(2.5, (0.0, 0.01, 0.08))
    _assert_close(gravity_torques(model, q), _mujoco_torques(model, q))
    _assert_close(gravity_torques(model, q, payload=load), _mujoco_torques(model, q, payload=load))


def test_mimic_prismatic_gains_and_params_match_mujoco(mimic_arm):
    model = mimic_arm
    assert [j.type for j in model.joints].count("prismatic") == 1 and model.joints[2].mimic is not None
    assert model.n_joints == len(model.joints) - 1  # the follower has no column
    rng = np.random.default_rng(5)
    phi = model.parameters.copy()
    phi += rng.normal(0, 2e-3, phi.size)  # geometry, tool, mimic multiplier and gains off nominal
    phi[model.parameter_index("mimic3")] = -0.69
    for g in model.gain_names:
        phi[model.parameter_index(g)] = rng.uniform(-0.02, 0.02)
    q = _poses(model, seed=11)
    load = Payload(20.0, (0.0, 0.05, 0.1))
    _assert_close(gravity_torques(model, q, phi, payload=load), _mujoco_torques(model, q, phi, payload=load))
    _assert_close(gravity_torques(model, q), _mujoco_torques(model, q))


@pytest.mark.parametrize("convention", ["mdh", "dh", "urdf"])
def test_random_chains_with_prismatic_joints_match_mujoco(convention):
    model = random_model(np.random.default_rng(21), 6, convention, prismatic=(1, 4))
    assert sum(not j.revolute for j in model.joints) == 2
    q = _poses(model, seed=2)
    g = (1.5, -2.0, -9.5)  # gravity off the z axis
    _assert_close(gravity_torques(model, q, gravity=g), _mujoco_torques(model, q, gravity=g))


def test_missing_inertials_are_refused_by_name_or_massless_when_asked():
    arm = load_model(HERE / "models" / "torso-arm.yaml")  # a prismatic lift, no inertials at all
    q = _poses(arm)
    with pytest.raises(ModelError, match=r"'torso_lift'.*'arm_1'.*missing='massless'"):
        gravity_torques(arm, q)
    np.testing.assert_array_equal(gravity_torques(arm, q, missing="massless"), 0.0)
    # some links given: the others count as massless
    joints = list(arm.joints)
    joints[0] = replace(joints[0], inertial=Inertial(30.0, (0.0, 0.05, -0.2), (1, 1, 1, 0, 0, 0)))
    joints[2] = replace(joints[2], inertial=Inertial(4.0, (0.1, 0.0, 0.02), (1, 1, 1, 0, 0, 0)))
    part = replace(arm, joints=tuple(joints))
    with pytest.raises(ModelError, match=r"'arm_1', 'arm_3' have none"):
        gravity_torques(part, q)
    tau = gravity_torques(part, q, missing="massless")
    assert np.abs(tau[:, 0] - 34.0 * 9.81).max() < 1e-9  # the lift carries both masses
    with_massless = replace(
        part,
        joints=tuple(
            replace(j, inertial=j.inertial or Inertial(1e-12, (0, 0, 0), (1e-4,) * 3 + (0,) * 3)) for j in joints
        ),
    )
    _assert_close(tau, _mujoco_torques(with_massless, q, massless=(1, 3)))


def test_derivative_matches_finite_differences_and_is_symmetric(mimic_arm):
    model = mimic_arm
    rng = np.random.default_rng(8)
    phi = model.parameters + rng.normal(0, 1e-3, model.parameters.size)
    load = Payload(10.0, (0.02, 0.0, 0.1))
    q = _poses(model, 6, seed=4)
    tau, dtau = gravity_torque_jacobian(model, q, phi, payload=load)
    np.testing.assert_array_equal(tau, gravity_torques(model, q, phi, payload=load))
    assert dtau.shape == (6, model.n_joints, model.n_joints)
    h = 1e-6
    for j in range(model.n_joints):
        e = h * np.eye(model.n_joints)[j]
        fd = (gravity_torques(model, q + e, phi, payload=load) - gravity_torques(model, q - e, phi, payload=load)) / (
            2 * h
        )
        np.testing.assert_allclose(dtau[:, :, j], fd, rtol=0, atol=1e-6 * np.abs(dtau).max())
    np.testing.assert_allclose(dtau, np.swapaxes(dtau, 1, 2), rtol=0, atol=1e-12 * np.abs(dtau).max())
    # the prismatic column: its own entry is zero (a translation turns nothing)
    c = model.joint_names.index("j4")
    np.testing.assert_allclose(dtau[:, c, c], 0.0, atol=1e-9)
    t1, d1 = gravity_torque_jacobian(model, q[0], phi, payload=load)
    np.testing.assert_array_equal(t1, tau[0])
    np.testing.assert_array_equal(d1, dtau[0])


def test_a_chain_with_inertials_gives_the_models_torques(mimic_arm):
    model = mimic_arm
    q = _poses(model, 5)
    chain = compile_chain(model)
    inertials = [j.inertial for j in model.joints]
    np.testing.assert_array_equal(gravity_torques(chain, q, inertials=inertials), gravity_torques(model, q))
    one = gravity_torques(model, q[2])
    assert one.shape == (model.n_joints,)
    np.testing.assert_array_equal(one, gravity_torques(model, q)[2])
    with pytest.raises(DataError, match=r"inertials= is needed with a Chain"):
        gravity_torques(chain, q)
    with pytest.raises(DataError, match=r"inertials= has 2 entries, expected one per row of the chain \(5\)"):
        gravity_torques(chain, q, inertials=inertials[:2])
    with pytest.raises(DataError, match=r"inertials= entry 1 must be an Inertial or None, got float"):
        gravity_torques(chain, q, inertials=[inertials[0], 3.0, *inertials[2:]])  # type: ignore[list-item]
    bad = Inertial(float("nan"), (0.0, 0.0, 0.0), (1, 1, 1, 0, 0, 0))  # a RobotModel refuses it; a list may hold it
    with pytest.raises(ModelError, match=r"^inertials\[1\]: inertial mass nan .* must be finite"):
        gravity_torques(chain, q, inertials=[inertials[0], bad, *inertials[2:]])


@pytest.mark.parametrize(
    ("mass", "com", "message"),
    [
        (-1.0, (0, 0, 0), r"payload= mass must be a finite non-negative number of kg, got -1.0"),
        (float("nan"), (0, 0, 0), r"payload= mass must be a finite non-negative number of kg, got nan"),
        (float("inf"), (0, 0, 0), r"payload= mass .* got inf"),
        (True, (0, 0, 0), r"payload= mass .* got True"),
        ("heavy", (0, 0, 0), r"payload= needs a mass in kg"),
        (1.0, (0, 0), r"payload= com must be 3 finite numbers"),
        (1.0, (0, float("nan"), 0), r"payload= com must be 3 finite numbers"),
        (1.0, (0, 0, 250.0), r"payload= com .* 250 m from the tool frame, more than 10 m: is it in mm\?"),
    ],
)
def test_bad_payloads_are_refused_naming_it(mass, com, message):
    with pytest.raises(DataError, match=message):
        Payload(mass, com)


def test_bad_arguments_are_refused_naming_them():
    model = load_builtin("paper-arm")
    q = _poses(model, 3)
    with pytest.raises(DataError, match=r"joint array has shape \(3, 6\), expected \(N, 7\)"):
        gravity_torques(model, q[:, :6])
    with pytest.raises(DataError, match=r"joint array has shape \(2, 3, 7\)"):
        gravity_torques(model, np.zeros((2, 3, 7)))
    bad = q.copy()
    bad[1, 2] = np.nan
    with pytest.raises(DataError, match=r"non-finite values in row\(s\) \[1\]"):
        gravity_torques(model, bad)
    with pytest.raises(DataError, match=r"gravity= must be 3 finite numbers"):
        gravity_torques(model, q, gravity=(0, -9.81))
    with pytest.raises(DataError, match=r"gravity= must be 3 finite numbers"):
        gravity_torques(model, q, gravity=(0, 0, np.inf))
    with pytest.raises(DataError, match=r"payload= must be a Payload\(mass, com\) or None, got tuple"):
        gravity_torques(model, q, payload=(1.0, (0, 0, 0)))  # type: ignore[arg-type]
    with pytest.raises(DataError, match=r"missing= must be one of error, massless, got 'zero'"):
        gravity_torques(model, q, missing="zero")
    assert np.all(np.isfinite(gravity_torques(model, q)))
    np.testing.assert_array_equal(gravity_torques(model, q, gravity=(0, 0, 0)), 0.0)

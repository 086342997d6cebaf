"""Joint friction, rotor inertia and a coupled motor's terms in the written YAML, MJCF and URDF.

The YAML holds every term and reads back bit for bit. The MJCF holds ``fv``, ``Ia`` and ``fc`` as the joints'
``damping``, ``armature`` and ``frictionloss``, and a coupled motor as a fixed tendon over the joints it turns
(coefficients C[m, j]) with ``armature`` ``Iam``, ``damping`` ``fvm`` and ``frictionloss`` ``fcm``: MuJoCo's
inverse dynamics of the written file (``mj_inverse``) equals the regressor's prediction to 1e-9 relative on
random states. MuJoCo's frictionloss is a soft dry-friction constraint, not ``fc sign(qd)``: in ``mj_inverse``
its force is ``-clamp((J qacc + b J qd) / R, -fc, fc)`` (b = 2 / (d_max t_c), about 105 1/s at MuJoCo's
default solref and solimp; R the constraint's regulariser), which is exactly ``fc sign(qd)`` once the speed
dominates. So with friction the written file is checked to 1e-9 where every joint and motor turns faster than
:data:`FAST` (0.1 rad/s, for these accelerations), and elsewhere to within 2 fc per joint (the ramp may even
oppose the motion when the acceleration dominates). URDF holds ``fv`` and ``fc`` as ``<dynamics>``, and one
warning names the armature, offsets and motor terms it leaves out.
"""

from __future__ import annotations

import warnings

import mujoco
import numpy as np
import pytest

from robotcal.core import RobotcalWarning
from robotcal.io import format_losses, load_builtin, load_model, mjcf_string, save_model, urdf_string
from robotcal.kinematics import joint_torques, torque_regressor
from robotcal.model import (
    INERTIA_FIELDS,
    dynamic_names,
    inertial_parameters,
    standard_parameters,
    with_dynamics,
    with_motors,
)

RTOL = 1e-9
FAST = 0.1  # rad/s: above it MuJoCo's frictionloss force is fc sign(qd) at these states (see the module)
C65 = 0.5


def _coupling() -> np.ndarray:
    C = np.eye(6)
    C[5, 4] = C65  # motor 6 also turns 0.5 times joint 5
    return C


def _arm(coulomb: bool, seed: int = 0):
    """The UR5e with drawn inertials, every joint's fv, Ia (and fc), and motor 6's Iam, fvm (and fcm)."""
    rng = np.random.default_rng(seed)
    base = load_builtin("ur5e")
    vals: dict[str, float] = {}
    for i, j in enumerate(base.joints, start=1):
        x = j.inertial
        six = np.asarray(x.inertia) * rng.uniform(0.8, 1.2)
        phi = standard_parameters(x.mass * rng.uniform(0.8, 1.2), np.asarray(x.com) + rng.normal(0, 0.01, 3), six)
        vals |= dict(zip([f"{f}{i}" for f in INERTIA_FIELDS], phi))
        vals |= {f"fv{i}": rng.uniform(0.2, 1.0), f"Ia{i}": rng.uniform(0.01, 0.1) + 1 / 3e3}
        vals |= {f"fc{i}": rng.uniform(0.1, 0.5) if coulomb else 0.0}
    motor = {"Iam6": 0.03 + 1e-13, "fvm6": 0.6, "fcm6": 0.4 if coulomb else 0.0}
    return with_motors(with_dynamics(base), _coupling(), motor).with_parameters(vals)


def _states(model, count: int = 1000, seed: int = 1):
    rng = np.random.default_rng(seed)
    lim = model.sampling_limits
    return rng.uniform(lim[:, 0], lim[:, 1], (count, 6)), rng.normal(0, 1, (count, 6)), rng.normal(0, 3, (count, 6))


def _mj_inverse(xml: str, q, qd, qdd) -> np.ndarray:
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    out = np.empty_like(q)
    for k in range(len(q)):
        d.qpos[:], d.qvel[:], d.qacc[:] = q[k], qd[k], qdd[k]
        mujoco.mj_inverse(m, d)
        out[k] = d.qfrc_inverse
    return out


def _written(model) -> str:
    with warnings.catch_warnings():
        warnings.simplefilter("error", RobotcalWarning)  # no fo: the MJCF holds every term, nothing to warn of
        return mjcf_string(model)


@pytest.fixture(scope="module")
def smooth():
    """No Coulomb friction: the rigid body, damping, armature and the motor's tendon, states and torques."""
    arm = _arm(coulomb=False)
    q, qd, qdd = _states(arm)
    return arm, (q, qd, qdd), _mj_inverse(_written(arm), q, qd, qdd)


def _relative(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per state, the largest joint difference relative to the largest torque."""
    return np.abs(a - b).max(axis=1) / np.abs(b).max(axis=1)


def test_mjcf_damping_armature_and_motor_tendon_match_the_regressor(smooth):
    arm, states, mj = smooth
    xml = _written(arm)
    assert f'<fixed name="motor6" armature="{0.03 + 1e-13!r}" damping="0.6"' in xml  # full precision
    assert '<joint joint="wrist_2" coef="0.5" />' in xml and '<joint joint="wrist_3" coef="1.0" />' in xml
    compiled = mujoco.MjModel.from_xml_string(xml)
    fr = inertial_parameters(arm)[60:84].reshape(6, 4)
    assert np.array_equal(compiled.dof_damping, fr[:, 0]) and np.array_equal(compiled.dof_armature, fr[:, 3])
    tau = joint_torques(arm, *states)
    assert _relative(mj, tau).max() <= RTOL
    # without the motor family the same file's torques are not explained: the tendon acts
    plain = joint_torques(with_dynamics(load_builtin("ur5e")).with_parameters(dict(zip(dynamic_names(arm)[:84], inertial_parameters(arm)[:84]))), *states)  # fmt: skip
    assert np.abs(mj - plain)[:, 4:].max() > 0.1


def test_the_tendons_armature_and_damping_are_the_motor_columns_prediction(smooth):
    """MuJoCo's tendon ``armature`` Iam and ``damping`` fvm act as the regressor's Iam6 and fvm6 columns."""
    arm, states, mj = smooth
    names = list(dynamic_names(arm))
    Y = torque_regressor(arm, *states)
    for name in ("Iam6", "fvm6"):
        without = _mj_inverse(_written(arm.with_parameters({name: 0.0})), *states)
        value = inertial_parameters(arm)[names.index(name)]
        want = Y[..., names.index(name)] * value
        assert np.abs(want[:, :4]).max() == 0.0 and np.abs(want).max() > 1e-3  # joints 5 and 6 only
        np.testing.assert_allclose(mj - without, want, rtol=0, atol=RTOL * np.abs(mj).max())


def test_mjcf_frictionloss_is_coulomb_friction_once_the_speed_dominates():
    arm = _arm(coulomb=True, seed=2)
    q, qd, qdd = _states(arm, 2000, seed=3)
    mj, tau = _mj_inverse(_written(arm), q, qd, qdd), joint_torques(arm, q, qd, qdd)
    C = _coupling()
    speed = np.abs(np.c_[qd, qd @ C[5]]).min(axis=1)  # every joint's and the motor's
    fast = speed > FAST
    assert 0.4 < fast.mean() < 0.7  # qd ~ N(0, 1): about half the states
    assert _relative(mj[fast], tau[fast]).max() <= RTOL
    fc = inertial_parameters(arm)[60:84].reshape(6, 4)[:, 1]
    bound = 2 * (fc + np.abs(C[5]) * arm.family("motor").value("fcm6"))
    assert np.all(np.abs(mj - tau) <= bound * (1 + 1e-9))  # the ramp below: within 2 fc
    assert _relative(mj[speed < 0.01], tau[speed < 0.01]).max() > 1e-3  # and there it differs


def test_urdf_has_damping_and_friction_and_one_warning_names_what_it_drops():
    arm = _arm(coulomb=True).with_parameters({"fo3": -0.25})
    with pytest.warns(RobotcalWarning) as caught:
        text = urdf_string(arm)
    assert len(caught) == 1
    msg = str(caught[0].message)
    fr = inertial_parameters(arm)[60:84].reshape(6, 4)
    for i, j in enumerate(arm.joints):  # every joint's fv and fc in full precision; its armature named
        assert f'<dynamics damping="{fr[i, 0]:.17g}" friction="{fr[i, 1]:.17g}" />' in text
        assert f"{j.name!r} (Ia{i + 1} = {fr[i, 3]:.4g})" in msg
    assert "URDF has no rotor inertia (armature)" in msg
    assert "motor6 turning 'wrist_2', 'wrist_3': Iam6 = 0.03, fvm6 = 0.6, fcm6 = 0.4" in msg
    assert "'elbow' (fo3 = -0.25)" in msg and "save_model's YAML keeps them" in msg
    assert "armature" not in text and "tendon" not in text
    # the MJCF holds all but the offset, and says so once; negative terms are written as 0, named
    neg = arm.with_parameters({"fv2": -0.1, "Iam6": -0.01})
    assert [x.split(":")[0] for x in format_losses(neg, "MJCF")] == ["MJCF has no constant joint torque", "MuJoCo has no negative damping, frictionloss or armature (a plain fit's value, no real drive's)"]  # fmt: skip
    with pytest.warns(RobotcalWarning, match=r"fv2 = -0\.1, Iam6 = -0\.01 written as 0") as caught:
        m = mujoco.MjModel.from_xml_string(mjcf_string(neg))
    assert len(caught) == 1 and m.dof_damping[1] == 0.0 and m.tendon_armature[0] == 0.0


def test_yaml_round_trip_is_exact(tmp_path):
    arm = _arm(coulomb=True).with_parameters({"fo2": 1 / 3, "fo5": -0.1 - 1e-15})
    save_model(arm, tmp_path / "m.yaml")
    back = load_model(tmp_path / "m.yaml")
    assert back.parameter_names == arm.parameter_names
    assert np.array_equal(back.parameters, arm.parameters)  # inertials, friction, offsets, armature, motor terms
    assert back.family("motor").coupling == arm.family("motor").coupling
    assert [j.inertial for j in back.joints] == [j.inertial for j in arm.joints]


def test_a_simulation_mujoco_resets_is_refused_not_logged(tmp_path, monkeypatch):
    """Zero armature on the UR5e's light wrist under the servo at 1 ms: MuJoCo finds a bad acceleration, resets the
    state and goes on (the log would be off by thousands of rad); simulate_torques refuses it, naming the time."""
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warning to MUJOCO_LOG.TXT in the working directory
    from robotcal.core import SimulationError
    from robotcal.design import excitation_limits, random_excitation
    from robotcal.simulation import LogFormat, simulate_torques

    arm = load_builtin("ur5e")
    tr = random_excitation(excitation_limits(arm, velocity=1.0, acceleration=3.0), base_frequency=0.5, harmonics=4, seed=1)  # fmt: skip
    with pytest.raises(SimulationError, match=r"became unstable at t = 0\.0\d+ s .*Ia = 0"):
        simulate_torques(with_dynamics(arm), tr, duration=0.5, log=LogFormat(sample_rate=200))  # every Ia = 0
    ok = simulate_torques(with_dynamics(arm, values={f"Ia{i}": 0.05 for i in range(1, 7)}), tr, duration=0.5,
                          log=LogFormat(sample_rate=200))  # fmt: skip
    assert np.abs(ok.truth.q - tr.evaluate(ok.truth.time)[0]).max() < 1e-3  # it tracks the command

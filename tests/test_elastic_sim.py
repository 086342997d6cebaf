"""The elastic as-built heavy arm in MuJoCo, and its calibration with the compliance family.

``kuka-kr210``'s as-built robot has elastic joints: in MuJoCo a motor-side joint (driven, read by
the encoder) and a link-side spring of stiffness 1/c_i; with a 150 kg payload its links sag by
millimetres. The gravity torques agree with MuJoCo's ``qfrc_bias`` at rest, the family's
deflection is MuJoCo's static equilibrium, and a calibration with the compliance family reaches
the noise floor where geometry alone cannot.
"""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
import pytest

from robotcal import Measurements, forward_kinematics, identify
from robotcal.io import ServoSettings, build_spec, load_builtin, load_builtin_as_built, mjcf_string
from robotcal.kinematics import Payload, gravity_torques, joint_values, with_payload
from robotcal.simulation import PointPlan, Simulator, study
from robotcal.workflow import calibrate

LOAD = Payload(150.0, (0.05, -0.02, 0.2))
SIGMA = 2e-5  # m per axis: a laser tracker's noise


def _tooled(model):
    """The measured point 0.28 m from the flange and off axis 6 (a tracker's reflector on a tool), so
    that axis 6 and its compliance move it."""
    tool = np.array(model.tool)
    tool[:3, 3] = (0.12, 0.06, 0.25)
    return replace(model, tool=tool)


@pytest.fixture(scope="module")
def nominal():
    return _tooled(with_payload(load_builtin("kuka-kr210"), LOAD))  # the estimator's: c = 0, the known payload


@pytest.fixture(scope="module")
def elastic():
    return _tooled(with_payload(load_builtin_as_built("kuka-kr210"), LOAD))


def _poses(model, n, seed):
    lim = model.sampling_limits
    return np.random.default_rng(seed).uniform(lim[:, 0], lim[:, 1], (n, model.n_joints))


def _stiffness(model):
    return np.array([1.0 / v for _, v in sorted(model.family("compliance").values)])


def test_gravity_torques_and_the_deflection_are_mujocos_at_rest(elastic):
    """tau against qfrc_bias at zero velocity (the link sides, payload included) to 1e-9 relative,
    and the link-side deflection is where MuJoCo's springs balance gravity."""
    mj = build_spec(elastic).compile()
    assert mj.nq == 12 and mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_BODY, "payload") >= 0
    motor = np.array([mj.joint(j.name).qposadr[0] for j in elastic.joints])
    link = np.array([mj.joint(j.name + "_link").qposadr[0] for j in elastic.joints])
    np.testing.assert_allclose(
        mj.jnt_stiffness[[mj.joint(j.name + "_link").id for j in elastic.joints]], _stiffness(elastic)
    )
    q = _poses(elastic, 30, 0)
    v = joint_values(elastic, q)  # the link-side values of the readings
    tau = gravity_torques(elastic.with_parameters({f"c{i}": 0.0 for i in range(1, 7)}), v, payload=LOAD)
    d = mujoco.MjData(mj)
    bias, spring = np.empty((len(q), 6)), np.empty((len(q), 6))
    for k in range(len(q)):
        d.qpos[motor], d.qpos[link], d.qvel[:] = q[k], v[k] - q[k], 0.0
        mujoco.mj_forward(mj, d)
        bias[k], spring[k] = d.qfrc_bias[link], d.qfrc_passive[link]
    scale = np.abs(bias).max()
    assert scale > 5e3  # N m: a heavy arm under 150 kg
    np.testing.assert_allclose(tau, bias, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(spring - bias, 0.0, rtol=0, atol=1e-9 * scale)  # at rest the springs hold it
    # the export is the simulator's model, bit for bit (springs and payload included)
    again = mujoco.MjModel.from_xml_string(mjcf_string(elastic))
    names = [k for k in dir(mj) if not k.startswith("_") and np.asarray(getattr(mj, k)).dtype != object]
    assert len(names) > 300 and {"jnt_stiffness", "qpos_spring", "dof_damping", "body_mass"} <= set(names)
    differ = [k for k in names if np.asarray(getattr(again, k)).tobytes() != np.asarray(getattr(mj, k)).tobytes()]
    assert differ == []


@pytest.mark.slow
def test_the_settled_arm_is_the_compliance_model_and_not_the_rigid_one(elastic):
    sim = Simulator(elastic)
    assert sim.elastic and not sim.gravity_compensation  # its springs, not the servos, carry the weight
    data = sim.settle(_poses(elastic, 6, 1))
    p_model = forward_kinematics(elastic, data.q)[:, :3, 3]  # readings are the motor side
    assert np.abs(p_model - data.position).max() < 1e-7
    rigid = elastic.with_parameters({f"c{i}": 0.0 for i in range(1, 7)})
    sag = np.linalg.norm(forward_kinematics(rigid, data.q)[:, :3, 3] - data.position, axis=1)
    assert sag.min() > 5e-4 and sag.max() > 2e-3  # millimetres


@pytest.fixture(scope="module")
def measured(nominal, elastic):
    """110 settled poses of the elastic as-built arm with geometric errors too, noise-free (seeded)."""
    s = study(
        nominal,
        points=PointPlan(random=110),
        errors=(5e-4, 5e-4),
        compliance=elastic.family("compliance"),
        seed=3,
        servo=ServoSettings(bandwidth=5.0),  # stiffer servos settle the heavy arm sooner (the readings are recorded)
        date="2026-12-20T00:00:00+00:00",
    )
    assert s.meta["payload"] == {"mass_kg": 150.0, "com_m": [0.05, -0.02, 0.2], "frame": "tool"}
    assert "c2" not in str(s.meta)  # the stiffnesses are truth: in the truth file only
    return s


@pytest.mark.slow
def test_noise_free_stiffnesses_are_recovered_within_one_percent(nominal, measured):
    # the as-built draw moves the base and tool frames too: "all" fits them with the rows
    res = identify(nominal, measured.data, "all,compliance")
    assert res.converged and res.rms_residual < 1e-5  # m: microns (tau is the nominal geometry's)
    got = dict(zip(res.names, np.asarray(res.identified)))
    truth = _stiffness(measured.truth)
    assert "c1" not in got and "c1" in res.unidentifiable  # no gravity torque on the vertical axis 1
    for i in (2, 3, 4, 5, 6):
        assert abs(1.0 / got[f"c{i}"] / truth[i - 1] - 1) < 0.01, (i, 1.0 / got[f"c{i}"], truth[i - 1])


@pytest.mark.slow
def test_geometry_alone_is_left_with_the_sag_and_compliance_reaches_the_noise_floor(nominal, measured, tmp_path):
    data = measured.data
    noisy = Measurements(data.q, data.position + np.random.default_rng(4).normal(0, SIGMA, data.position.shape))
    floor = np.sqrt(3) * SIGMA * 1e3  # mm: the RMS of the noise of a 3-D point (the comparisons are in mm)
    rigid = calibrate(nominal, noisy, "all", holdout=0.25, seed=0)
    assert rigid.holdout.comparison.after.rms > 0.5  # mm: geometry cannot absorb the sag
    elastic = calibrate(nominal, noisy, "all,compliance", holdout=0.25, seed=0)
    after = elastic.holdout.comparison.after.rms
    assert after < 1.1 * floor, (after, floor)
    assert after < 0.1 * rigid.holdout.comparison.after.rms
    # the result folder and its report state the assumptions, the deflection map and what ignoring it leaves
    from robotcal.report import write_report
    from robotcal.workflow import read_bundle, write_bundle

    write_bundle(elastic, tmp_path / "res", noisy)
    c = read_bundle(tmp_path / "res").summary.extra["compliance"]
    assert c["payload"] == {"mass_kg": 150.0, "com_m": [0.05, -0.02, 0.2], "frame": "tool"}
    assert c["stiffness"]["c1"] is None and abs(c["stiffness"]["c2"] / 5e6 - 1) < 0.05
    assert c["heldout_after_mm"]["rms"] == pytest.approx(after, rel=1e-9)
    assert c["heldout_ignored_mm"]["rms"] > 10 * after and c["deflection_mm"]["p95"] > 1.0  # mm
    page = write_report(tmp_path / "res").read_text(encoding="utf-8")
    assert "<h2>Joint compliance</h2>" in page and "Predicted tool deflection under gravity and payload" in page
    assert "Held-out position errors: compliance ignored and modelled" in page


def test_a_negative_compliance_is_exported_rigid_with_a_warning_and_not_simulated(elastic):
    from robotcal.core import RobotcalWarning, SimulationError

    odd = elastic.with_parameters({"c3": -1e-8})
    with pytest.warns(RobotcalWarning, match=r"compliance c3 < 0 has no spring: written as rigid"):
        text = mjcf_string(odd)
    assert 'name="a3_link"' not in text and 'name="a2_link"' in text
    with pytest.raises(SimulationError, match=r"joint 'a3': compliance c3 = -1e-08 is negative"):
        Simulator(odd)

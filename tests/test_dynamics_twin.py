"""The dynamic identification case on a simulated as-built twin (``robotcal dynamics --simulate``), the
dynamics report, and the physical fit's margin inside the rigid bodies.

The twin's inertials and friction are drawn with a seed; the estimator starts from the nominal robot
(the file's inertials, zero friction) and sees only the simulated, filtered torques. The held-out
trajectory is a second, random Fourier trajectory. Identified inertials written as MJCF and simulated
again in MuJoCo must reproduce the measured held-out torques within 1.5 times the noise sigma.
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from robotcal.apps.cli import main
from robotcal.core import RobotcalWarning
from robotcal.identification._physical import MARGIN, _link_params, _log_cholesky
from robotcal.io import load_builtin
from robotcal.model import Inertial, inertial_parameters, mass_properties, standard_parameters, with_dynamics
from robotcal.workflow import DynamicsPlan, simulable_xml, simulated_dynamics, torque_errors
from robotcal.workflow._dynamic_arrays import base_values

SIGMA = 0.2  # N m, the plan's default noise
PLAN = DynamicsPlan(duration=5.0, sample_rate=500.0, decimate=12, design_evaluations=0, design_starts=1)  # cheap


@pytest.fixture(scope="module")
def case():
    return simulated_dynamics(load_builtin("ur5e"), seed=1, plan=PLAN, physical=True)


def _principal(phi):
    m, _, six = mass_properties(phi)
    ixx, iyy, izz, ixy, ixz, iyz = six
    return np.linalg.eigvalsh(np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]))


def test_the_margin_keeps_a_thin_rod_strictly_inside_and_its_jacobian_is_exact():
    """A link at the thin-rod edge (A + B = C) is moved inside by the stated margin; the Jacobian with the
    margin's term matches central differences."""
    rod = standard_parameters(2.0, [0.1, 0.0, 0.0], [0.0, 0.05, 0.05, 0.0, 0.0, 0.0])  # A = 0: A + B = C
    phi, _ = _link_params(_log_cholesky(rod))
    e = _principal(phi)
    assert (e[0] + e[1] - e[2]) / e[2] >= 2 * MARGIN / (1 + 3 * MARGIN) * (1 - 1e-9)
    np.testing.assert_allclose(phi[[0, 1, 7, 9]], rod[[0, 1, 7, 9]], rtol=1e-3)  # otherwise the same body
    theta = np.random.default_rng(0).normal(0, 0.5, 10)
    _, D = _link_params(theta)
    h = 1e-6
    for k in range(10):
        step = np.eye(10)[k] * h
        fd = (_link_params(theta + step)[0] - _link_params(theta - step)[0]) / (2 * h)
        np.testing.assert_allclose(D[:, k], fd, rtol=1e-6, atol=1e-9)
    # MuJoCo compiles the arm with that link
    arm = load_builtin("ur5e")
    m, c, six = mass_properties(phi)
    joints = (replace(arm.joints[0], inertial=Inertial(mass=m, com=c, inertia=six)), *arm.joints[1:])
    assert "<mujoco" in simulable_xml(replace(arm, joints=joints))


@pytest.mark.slow  # about 5 s of CPU: the whole --simulate case, the re-simulation check
def test_the_twin_is_identified_and_its_mjcf_reproduces_the_held_out_torques(case):
    base = load_builtin("ur5e")
    c = case.calibration
    # the estimator started from the nominal robot, not the twin: the file's inertials and zero friction
    np.testing.assert_array_equal(inertial_parameters(c.model), inertial_parameters(with_dynamics(base)))
    plain = np.array(case.errors["calibrated"]["torque_rms"])
    nominal = np.array(torque_errors(with_dynamics(base), case.held)["torque_rms"])
    assert np.all(plain <= 1.5 * SIGMA) and np.all(plain < nominal / 3), (plain, nominal)
    # every link a rigid body strictly inside the set, and the MJCF simulated again matches the measured torques
    ph = case.physical
    assert ph is not None and all(j.inertial is not None for j in ph.model.joints)
    assert ph.to_dict()["margin"] == MARGIN and case.to_dict()["physical"]["margin"] == MARGIN
    again = np.array(case.errors["resimulated"]["torque_rms"])
    assert again.shape == (6,) and np.all(again <= 1.5 * SIGMA), again / SIGMA
    assert np.all(np.array(case.errors["physical"]["torque_rms"]) <= 1.5 * SIGMA)
    # the truth only as validation: the held-out prediction is close to the noise-free torques
    v = case.validation
    # 0.6 sigma before the dead-band (0.05 rad/s) dropped a fifth of this short log's samples: 0.64 on joint 1
    assert np.all(np.array(v["calibrated_rms_against_noise_free_nm"]) <= 0.7 * SIGMA)
    fv = v["viscous_nm_s_per_rad"]
    assert np.all(np.abs(np.array(fv["identified"]) - fv["truth"]) <= 0.1)
    json.dumps(case.to_dict(), allow_nan=False)  # result.json's entry


@pytest.mark.slow
def test_base_values_of_the_plain_vector_are_its_base_estimates(case):
    """The combination rule that states the physical fit's (and the truth's) base parameters, checked on the
    plain fit itself: the identified vector's combinations are the identified base parameters."""
    c = case.calibration
    model = c.calibrated
    from robotcal.model import dynamic_names

    values = dict(zip(dynamic_names(model), inertial_parameters(model).tolist()))
    got = base_values(c, values)
    res = c.result
    at = {n: i for i, n in enumerate(res.names)}
    assert len(got) == len(res.identifiability.base) == 58
    for b, v in got.items():
        ident = res.identified[at[b]]
        assert abs(v - ident) <= 1e-9 * max(1.0, abs(ident)), b


@pytest.mark.slow
def test_the_bundle_and_its_report_show_the_dynamics(case, tmp_path):
    """The bundle's held-out torques and the report's dynamics sections (the whole report: the study below)."""
    from robotcal.report._dynamics import dynamics_sections
    from robotcal.report._html import _img, _png, _table
    from robotcal.workflow import read_bundle, write_bundle

    write_bundle(case.calibration, tmp_path / "r", case.data, sources={"dynamics": case.to_dict()})
    b = read_bundle(tmp_path / "r")
    n = case.to_dict()["held_out_samples"]
    assert b.arrays["dynamics_measured"].shape == (n, 6) == b.arrays["dynamics_physical"].shape
    rms = np.sqrt(np.mean((b.arrays["dynamics_measured"] - b.arrays["dynamics_predicted"]) ** 2, axis=0))
    np.testing.assert_allclose(rms, case.errors["calibrated"]["torque_rms"], rtol=1e-12)
    doc = "".join(dynamics_sections(b.summary, b.arrays, _table, _png, _img))
    for text in ("Dynamics: joint torques", "residual spectrum per joint", "Base parameters", "MJCF simulated again",
                 "Against the simulated truth", f"margin {MARGIN:g}"):  # fmt: skip
        assert text in doc, text
    assert doc.count("<tr><td") >= 58  # a row per base parameter at least


def test_the_residual_spectrum_integrates_to_the_variance():
    from robotcal.report._dynamics import residual_spectrum

    x = np.random.default_rng(2).normal(0, 0.3, (4000, 2))
    f, p = residual_spectrum(x, fs=200.0)
    assert p.shape == (len(f), 2) and f[-1] == 100.0
    np.testing.assert_allclose(np.trapezoid(p, f, axis=0), 0.09, rtol=0.1)  # white: flat at 2 sigma^2 / fs
    assert np.allclose(np.median(p, axis=0), 2 * 0.09 / 200.0, rtol=0.15)


@pytest.mark.slow
def test_dynamics_simulate_refuses_log_options_and_a_model_without_inertials(tmp_path, capsys):
    code = main(["dynamics", "--model", "ur5e", "--simulate", "--ratios", "2", "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "--ratios" in err and "--simulate makes its own log" in err and "Traceback" not in err
    assert main(["dynamics", "--model", "ur5e", "--simulate", "--holdout", "0.5"]) == 2
    assert "--holdout describe(s) a log read with --data" in capsys.readouterr().err
    assert main(["dynamics", "--model", "ur5e", "--data", str(tmp_path / "x.csv")]) == 2
    assert "--out DIR is needed with --data" in capsys.readouterr().err
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(
        '<robot name="bare"><link name="a"/><link name="b"/><joint name="j1" type="revolute"><parent link="a"/>'
        '<child link="b"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>'
    )
    code = main(["dynamics", "--model", str(urdf), "--simulate", "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "no inertial" in err and "'j1'" in err, err


@pytest.mark.study  # the command line end to end, with the design and the physical fit: about 40 s of CPU
def test_dynamics_simulate_writes_the_result_folder_and_report(tmp_path, capsys):
    out = tmp_path / "twin"
    argv = ["dynamics", "--model", "ur5e", "--simulate", "--physical", "--out", str(out), "--json"]
    assert main([*argv, "--duration", "6", "--evaluations", "100", "--seed", "4"]) == 0
    summary = json.loads(capsys.readouterr().out)
    dyn = summary["dynamics"]
    assert json.loads((out / "result.json").read_text())["dynamics"] == dyn
    assert np.all(np.array(dyn["resimulated"]["torque_rms"]) <= 1.5 * SIGMA)
    assert dyn["excitation"]["score"] <= dyn["excitation"]["start_score"]
    assert {"physical.yaml", "physical.xml"} <= set(dyn["physical"]["files"]) and (out / "physical.xml").exists()
    assert "report.html" in summary["files"] and "Dynamics: joint torques" in (out / "report.html").read_text()
    assert main(["report", str(out)]) == 0  # robotcal report makes the same sections again
    assert "residual spectrum per joint" in (out / "report.html").read_text()


@pytest.mark.study  # two more runs of the case
def test_same_seed_same_result_and_another_seed_another_twin(case):
    again = simulated_dynamics(load_builtin("ur5e"), seed=1, plan=PLAN, physical=True)
    assert json.dumps(again.to_dict()) == json.dumps(case.to_dict())
    other = simulated_dynamics(load_builtin("ur5e"), seed=2, plan=PLAN)
    a, b = (c.validation["viscous_nm_s_per_rad"]["truth"] for c in (case, other))
    assert a != b


@pytest.mark.study  # a second twin, about 5 s of CPU
def test_the_twin_drops_the_samples_where_mujocos_dry_friction_is_soft(case):
    assert case.plan.dead_band == 0.05 and case.to_dict()["plan"]["dead_band_rad_s"] == 0.05
    plan = replace(PLAN, dead_band=0.0)
    dense = simulated_dynamics(load_builtin("ur5e"), seed=1, plan=plan)
    assert len(case.data) < 0.9 * len(dense.data)  # the band dropped samples where a joint turns slowly
    band, none = case.validation["base_parameters"], dense.validation["base_parameters"]
    # MuJoCo's frictionloss falls short of fc sign(qd) below about 0.05 rad/s: with those samples the base
    # parameters sit further from the truth's combinations, in their standard errors
    assert band["max_abs_z"] < none["max_abs_z"] and band["within_2_std"] >= none["within_2_std"]


@pytest.fixture(scope="module")
def coupled():
    C = np.eye(6)
    C[5, 4] = 0.5  # motor 6 also turns 0.5 times joint 5: a coupled wrist
    plan = replace(PLAN, coupling=tuple(map(tuple, C)))
    return simulated_dynamics(load_builtin("ur5e"), seed=1, plan=plan, physical=True)


@pytest.mark.slow  # about 5 s of CPU: the --simulate case with a coupled motor, a MuJoCo fixed tendon
def test_a_coupled_motor_twin_is_identified_and_its_mjcf_tendon_reproduces_the_held_out_torques(coupled):
    from robotcal.io import mjcf_string, motor_tendons

    c = coupled.calibration
    assert c.model.family("motor").values == ()  # the estimator's motor terms start at 0
    truth = coupled.validation["motor_terms"]["truth"]
    assert set(truth) == {"Iam6", "fvm6", "fcm6"} and min(truth.values()) > 0
    assert {"Iam6", "fvm6", "fcm6"} <= set(c.result.identifiability.base)
    for key in ("calibrated", "physical", "resimulated"):  # the re-simulated MJCF has the identified tendon
        assert np.all(np.array(coupled.errors[key]["torque_rms"]) <= 1.5 * SIGMA), (key, coupled.errors[key])
    got = coupled.validation["motor_terms"]["identified"]
    assert abs(got["fvm6"] - truth["fvm6"]) <= 0.25 * truth["fvm6"], got
    (tendon,) = motor_tendons(coupled.physical.model)
    assert tendon["joints"] == [("wrist_2", 0.5), ("wrist_3", 1.0)]
    ph = coupled.physical.model.family("motor")
    assert tendon["armature"] == ph.value("Iam6") >= 0 and tendon["damping"] == ph.value("fvm6") >= 0
    with pytest.warns(RobotcalWarning, match="no constant joint torque: the offset"):  # fo: no MJCF element
        assert f'armature="{ph.value("Iam6")!r}"' in mjcf_string(coupled.physical.model)
    assert coupled.to_dict()["plan"]["coupling"][5] == [0.0, 0.0, 0.0, 0.0, 0.5, 1.0]


def test_dynamics_simulate_names_a_bad_coupling(capsys):
    assert main(["dynamics", "--model", "ur5e", "--simulate", "--coupling", "7,5=0.5", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "--coupling: '7,5=0.5' is not M,J=C with motor and joint in 1..6" in err and "Traceback" not in err

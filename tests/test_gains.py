"""Encoder gains: the joint value is (1 + k) q + offset for the reading q; identified like the rest."""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pytest

from conftest import perturbed
from robotcal import forward_kinematics, identify, load_builtin
from robotcal.apps.cli import main
from robotcal.core import ModelError, ParameterError, RobotcalWarning
from robotcal.core import _units as units
from robotcal.design import candidate_poses, design_poses
from robotcal.io import (  # the public names: the ones the docs promise warn
    ServoSettings,
    load_as_built,
    load_model,
    mjcf_string,
    model_to_dict,
    save_model,
    urdf_string,
    write_csv,
)
from robotcal.kinematics import joint_jacobian, joint_values, parameter_jacobian
from robotcal.measure import Measurements
from robotcal.params import select_names, select_parameters
from robotcal.report._html import _fmt
from robotcal.simulation import Simulator

# A small arm with a prismatic joint, a mimic follower (row 3 follows row 2) and a tool offset.
ARM = """
name: gained
units: {length: mm, angle: deg}
joints:
  - {name: j1, theta: 0, d: 300, a: 0, alpha: 0, limits: [-170, 170]}
  - {name: j2, theta: 10, d: 0, a: 50, alpha: 90, limits: [-120, 120]}
  - {name: j3, theta: 5, d: 0, a: 250, alpha: 0, limits: [-120, 120], mimic: {joint: j2, multiplier: -0.5}}
  - {name: j4, type: prismatic, theta: 0, d: 100, a: 200, alpha: 0, limits: [0, 200]}
  - {name: j5, theta: 0, d: 0, a: 80, alpha: 90, limits: [-170, 170]}
tool: {xyz: [40, 30, 60]}
"""


@pytest.fixture()
def arm(tmp_path):
    p = tmp_path / "arm.yaml"
    p.write_text(ARM + "as_built: {gain1: 0.001, gain2: -0.002, gain4: 0.003, d1: 300.5}\n")
    return load_model(p), load_as_built(p), p


def test_layout_units_scales_and_groups(arm):
    model, truth, _ = arm
    assert model.gain_names == ("gain1", "gain2", "gain4", "gain5")  # none on the follower (row 3)
    rows = model.parameter_index("tool_x")  # the gains sit between the joint rows and the tool frame
    assert [model.parameter_index(g) for g in model.gain_names] == list(range(rows - 4, rows))
    assert all(model.parameter_units[model.parameter_index(g)] == "1" for g in model.gain_names)
    assert np.all(model.parameter_scales[[model.parameter_index(g) for g in model.gain_names]] == 1e-3)
    assert np.all(model.encoder_gains == 0.0) and truth.encoder_gains.tolist() == [0.001, -0.002, 0.003, 0.0]
    names = lambda spec: select_names(model, spec)  # noqa: E731
    assert names("gains") == names("gain*") == list(model.gain_names)
    assert not set(names("all")) & set(model.gain_names) and not set(names("dh")) & set(model.gain_names)
    assert names("all,gains,-gain5") == sorted(set(names("all")) | {"gain1", "gain2", "gain4"}, key=names("*").index)


def test_gain_columns_match_finite_differences(arm):
    """d pose / d gain_i = q_i times the joint's column (a follower adds to its leader's), vs central differences."""
    model, _, _ = arm
    rng = np.random.default_rng(4)
    phi = model.parameters + rng.normal(0, 0.05, model.parameters.size)  # gains of a few % too
    q = rng.uniform(-1, 1, (15, model.n_joints)) * [1, 1, 0.1, 1]
    _, J = parameter_jacobian(model, q, phi)
    _, Jq = joint_jacobian(model, q, phi)
    h = 1e-6
    for name in (*model.gain_names, "mimic3", "theta2"):
        e = np.zeros_like(phi)
        e[model.parameter_index(name)] = h
        fd = (forward_kinematics(model, q, phi + e) - forward_kinematics(model, q, phi - e))[:, :3, 3] / (2 * h)
        np.testing.assert_allclose(J[:, :3, model.parameter_index(name)], fd, atol=1e-8, err_msg=name)
    for c in range(model.n_joints):  # the joint Jacobian is with respect to the readings
        e = np.zeros_like(q)
        e[:, c] = h
        fd = (forward_kinematics(model, q + e, phi) - forward_kinematics(model, q - e, phi))[:, :3, 3] / (2 * h)
        np.testing.assert_allclose(Jq[:, :3, c], fd, atol=1e-8)
    # on a row of its own the gain column is exactly q_i times the joint's (offset's) column
    k1, t1 = model.parameter_index("gain1"), model.parameter_index("theta1")
    np.testing.assert_allclose(J[:, :, k1], q[:, :1] * J[:, :, t1], rtol=0, atol=1e-15)
    v = joint_values(model, q, phi)  # the follower takes its leader's corrected value
    k2 = phi[model.parameter_index("gain2")]
    np.testing.assert_allclose(v[:, 2], phi[model.parameter_index("mimic3")] * (1 + k2) * q[:, 1], rtol=1e-15)


def test_simulator_reports_readings_and_tracks_commands_in_reading_units(arm):
    _, truth, _ = arm
    sim = Simulator(truth, servo=ServoSettings(gravity_compensation=True))
    q = np.array([[0.3, 0.5, 0.05, -0.4], [-0.6, -0.2, 0.12, 0.9]])
    got = sim.settle(q)
    np.testing.assert_allclose(got.q, q, atol=1e-6)  # the servo closes on the reading: qpos = (1 + k) command
    np.testing.assert_allclose(sim.mj_data.qpos[[0, 1, 3, 4]], (1 + truth.encoder_gains) * got.q[-1], rtol=1e-12)
    np.testing.assert_allclose(got.position, forward_kinematics(truth, got.q)[:, :3, 3], atol=1e-12)
    tool, _ = sim.frames_at(q)
    np.testing.assert_allclose(tool, forward_kinematics(truth, q), atol=1e-12)


@pytest.mark.slow
def test_gain_errors_of_a_tenth_percent_are_recovered_from_the_simulator():
    """Noise-free MuJoCo data at designed poses: 0.1 % gain errors come back to 1e-6 of themselves."""
    design = load_builtin("ur5e")
    k = np.array([1e-3, -1e-3, 1e-3, -1e-3, 1e-3, -1e-3])
    spec = "dh,gains"
    dh = [design.parameter_names[i] for i in select_parameters(design, "dh")]
    truth = perturbed(design, np.random.default_rng(5), 2e-4, 2e-4, names=dh)  # geometric errors as well
    truth = truth.with_parameters(dict(zip(design.gain_names, k)))
    plan = design_poses(design, candidate_poses(design, 300, seed=1), 24, spec)
    data = Simulator(truth).settle(plan.q)  # readings and tool positions from the simulator's state
    res = identify(design, data, spec)
    assert res.converged and set(design.gain_names) <= set(res.names)
    got = dict(zip(res.names, res.identified))
    err = np.array([got[g] for g in design.gain_names]) - k
    assert np.all(np.abs(err) <= 1e-6 * np.abs(k)), err
    assert res.units[res.names.index("gain1")] == "1"


@pytest.mark.study  # a multi-seed study: make test-studies
def test_gain_standard_errors_match_the_scatter_over_seeds():
    """300 noisy fits (kinematic data generator): trace(empirical cov) / trace(predicted cov) in [0.85, 1.15]."""
    design = load_builtin("ur5e")
    k = np.array([1e-3, -1e-3, 1e-3, -1e-3, 1e-3, 0.0])
    truth = design.with_parameters(dict(zip(design.gain_names, k)))
    spec = "gains,joint_offsets,-gain6,-theta6"  # the tool sits on joint 6's axis: positions cannot see it
    q = design_poses(design, candidate_poses(design, 200, seed=2), 12, spec).q
    p = forward_kinematics(truth, q)[:, :3, 3]
    gains = list(design.gain_names[:5])
    est, cov = [], []
    for seed in range(300):
        noisy = Measurements(q, p + np.random.default_rng(seed).normal(0, 1e-4, p.shape))
        r = identify(design, noisy, spec)
        i = [r.names.index(g) for g in gains]
        est.append(r.identified[i])
        cov.append(r.covariance[np.ix_(i, i)])
    ratio = np.trace(np.cov(np.array(est).T)) / np.trace(np.mean(cov, axis=0))
    assert 0.85 <= ratio <= 1.15, ratio


def test_yaml_round_trip_keeps_gains_and_exports_warn(arm, tmp_path):
    _, truth, _ = arm
    assert model_to_dict(truth)["joints"][1]["gain"] == -0.002 and "gain" not in model_to_dict(truth)["joints"][2]
    save_model(truth, tmp_path / "t.yaml")
    back = load_model(tmp_path / "t.yaml")
    assert back.encoder_gains.tolist() == truth.encoder_gains.tolist()
    assert mjcf_string.__module__ == "robotcal.io._mjcf"  # not the writer's mjcf_xml, which has no warning
    for export, fmt in ((urdf_string, "URDF"), (mjcf_string, "MJCF")):
        with pytest.warns(
            RobotcalWarning, match=rf"{fmt} has no encoder gain.*'j1' \(\+1000 ppm\), 'j2' \(-2000 ppm\)"
        ):
            export(truth)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            export(truth.with_parameters(dict.fromkeys(truth.gain_names, 0.0)))  # zero gains: silent
            export(truth.with_parameters(dict.fromkeys(truth.gain_names, 5e-17)))  # a fit's rounding: silent too
        with pytest.warns(RobotcalWarning, match=r"'j1' \(\+0\.001 ppm\)"):
            export(truth.with_parameters(dict.fromkeys(truth.gain_names, 0.0) | {"gain1": 1e-9}))


def test_bad_gains_name_the_parameter(arm, tmp_path, capsys):
    model, _, path = arm
    with pytest.raises(ParameterError, match=r"'gain9'.*no joint 9 \(it has 5 joints"):
        select_parameters(model, "gain9")
    with pytest.raises(ParameterError, match=r"'gain3'.*joint 3 \('j3'\).*mimics 'j2'.*gain2"):
        identify(model, Measurements(np.zeros((3, 4)), np.zeros((3, 3))), "gain3")
    with pytest.raises(ParameterError, match="gain9"):
        model.with_parameters({"gain9": 1e-3})
    bad = tmp_path / "bad.yaml"
    bad.write_text(ARM + "as_built: {gain9: 0.001}\n")
    with pytest.raises(ModelError, match=rf"{bad}: as_built: encoder gain 'gain9'"):
        load_as_built(bad)
    bad.write_text(ARM.replace("multiplier: -0.5}", "multiplier: -0.5}, gain: 0.001"))
    with pytest.raises(ModelError, match=r"joints\[3\].*'j3': a mimic joint has no encoder gain"):
        load_model(bad)
    bad.write_text(ARM.replace("limits: [0, 200]}", "limits: [0, 200], gain: -1}"))
    with pytest.raises(ModelError, match=r"joints\[4\].*encoder gain -1.0 must be a finite number above -1"):
        load_model(bad)
    # the CLI: exit status 2 and the message, no traceback
    ur = load_builtin("ur5e")
    q = candidate_poses(ur, 12, seed=0)
    write_csv(tmp_path / "d.csv", Measurements(q, forward_kinematics(ur, q)[:, :3, 3]), ur)
    code = main(["identify", "--model", "ur5e", "--data", str(tmp_path / "d.csv"), "--params", "d*,gain9"]
                + ["--out", str(tmp_path / "out"), "--quiet"])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2 and "gain9" in err and "no joint 9" in err and "Traceback" not in err


def test_cli_identifies_gains_and_the_bundle_says_what_urdf_loses(arm, tmp_path, capsys):
    _, truth, path = arm
    q = np.random.default_rng(1).uniform(-1, 1, (30, 4)) * [1.5, 1, 0.08, 1.5] + [0, 0, 0.1, 0]
    write_csv(tmp_path / "d.csv", Measurements(q, forward_kinematics(truth, q)[:, :3, 3]), truth)
    out = tmp_path / "out"
    code = main(["identify", "--model", str(path), "--data", str(tmp_path / "d.csv"), "--params", "gains"]
                + ["--holdout", "0", "--out", str(out), "--quiet"])  # fmt: skip
    assert code == 0, capsys.readouterr().err
    doc = json.loads((out / "result.json").read_text())
    got = {p["name"]: p for p in doc["parameters"]}
    assert got["gain2"]["unit"] == "1" and abs(got["gain2"]["identified"] + 0.002) < 1e-9
    assert abs(got["gain4"]["identified"] - 0.003) < 1e-9 and abs(got["gain1"]["identified"] - 0.001) < 1e-9
    assert load_model(out / "calibrated.yaml").joints[1].gain == pytest.approx(-0.002, abs=1e-9)
    assert any("calibrated.urdf and calibrated.xml leave out the encoder gains" in w for w in doc["warnings"])
    assert _fmt(-0.002, "1") == ("-0.20000", "%") and _fmt(0.25, "m") == ("250.0000", "mm")  # the report's cells


def test_units_convert_round_trip_and_format():
    assert units.is_length("m") and units.is_angle("rad") and not units.is_length("1") and not units.is_angle("1")
    assert units.kind("1") == "ratio" and units.kind("rad/(N m)") == "rotational compliance"
    assert units.quotient("m", "rad") == "m/rad" and units.quotient("rad", "rad") == "1"
    assert units.file_factor("m", length="mm") == 1e-3 and units.file_factor("rad", angle="deg") == math.pi / 180
    assert units.file_factor("m/rad", length="mm", angle="deg") == 1e-3 / (math.pi / 180)
    assert units.file_factor("rad/m", length="cm", angle="deg") == (math.pi / 180) / 1e-2
    assert units.file_factor("1", length="mm", angle="deg") == 1.0
    assert units.file_factor("rad/(N m)", length="mm", angle="deg") == (math.pi / 180) / 1e-3
    v = np.random.default_rng(0).normal(0, 1, 50)
    for si, shown in units._DISPLAY_SI.items():
        if shown in units.UNITS and si != shown:
            back = units.to_si(units.from_si(v, shown, si), shown, si)
            np.testing.assert_allclose(back, v, rtol=5e-16, atol=0, err_msg=si)  # two roundings
    assert units.from_si(0.25, "rad", "deg") == np.degrees(0.25) and units.from_si(0.25, "rad", "mdeg") == 0.25 * (
        57295.77951308232
    )
    assert units.format_value(1.5e-3, "m", ".3g", small=True) == "1.5 mm"
    assert units.format_value(2e-3, "rad", ".3g", small=True) == "2 mrad"
    assert units.format_value(1e-3, "1", ".4g") == "0.1 %" and units.format_value(1.2e-6, "1", ".2g", small=True) == (
        "1.2 ppm"
    )
    with pytest.raises(ParameterError, match="cannot show a value of unit 'm' in 'deg'"):
        units.from_si(1.0, "m", "deg")
    with pytest.raises(ParameterError, match="unknown unit 'furlong'"):
        units.kind("furlong")

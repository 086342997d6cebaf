"""A parameter family from outside the package: a strain-wave gear's cyclic transmission error.

Per independent joint i the joint value gains ``a_i sin(q_i) + b_i cos(q_i)`` (q_i the reading).
Nothing under ``src/`` names this family: it is registered here, added to a robot with
``with_family``, differentiated by the kinematics, fitted by ``identify`` and ``calibrate``,
written into the result folder's robot file, read back, validated and reported.
"""

from __future__ import annotations

import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from robotcal import Measurements, calibrate, forward_kinematics, identify, load_builtin, load_model, save_model
from robotcal.core import ModelError
from robotcal.kinematics import compile_chain, joint_jacobian, parameter_jacobian
from robotcal.model import TRANS_Z, Family, Motion, Param, register_family
from robotcal.params import ParameterSpace, select_names
from robotcal.workflow import read_bundle, validate, write_bundle


@dataclass(frozen=True)
class StrainWave(Family):
    """``a_i sin(q_i) + b_i cos(q_i)`` added to joint i's value (rad, or m on a prismatic joint)."""

    kind = "strain_wave"
    patterns = ("wave_a{i}", "wave_b{i}")
    group = "wave"

    def params(self, model):
        out = []
        for i, j in enumerate(model.joints):
            if j.mimic is None:
                u = "rad" if j.revolute else "m"
                out += [
                    Param(
                        name=f"wave_{f}{i + 1}",
                        unit=u,
                        scale=1e-3,
                        nominal=self.value(f"wave_{f}{i + 1}"),
                        joint=i,
                        field=f,
                    )
                    for f in "ab"
                ]
        return tuple(out)

    def joint_map(self, q, phi):
        return None, phi[0::2] * np.sin(q) + phi[1::2] * np.cos(q)

    def joint_partials(self, q, phi):
        factors = np.empty((q.shape[0], 2 * q.shape[1]))
        factors[:, 0::2], factors[:, 1::2] = np.sin(q), np.cos(q)
        return np.repeat(np.arange(q.shape[1]), 2), factors

    def joint_rate(self, q, phi):
        return phi[0::2] * np.cos(q) - phi[1::2] * np.sin(q)


register_family(StrainWave)


@register_family
@dataclass(frozen=True)
class Liar(Family):
    kind, patterns = "liar", ("liar{i}",)

    def params(self, model):
        return (Param(name="theta1", unit="rad", scale=1e-3, nominal=0.0),)


ARM = load_builtin("ur5e").with_parameters({"tool_x": 0.06, "tool_y": 0.04})  # off joint 6's axis: it sees q6
TRUE_A = np.array([8e-4, -6e-4, 5e-4, -9e-4, 7e-4, 4e-4])
TRUE_B = np.array([-5e-4, 7e-4, -4e-4, 6e-4, -8e-4, 3e-4])
TRUE = {**{f"wave_a{i + 1}": a for i, a in enumerate(TRUE_A)}, **{f"wave_b{i + 1}": b for i, b in enumerate(TRUE_B)}}


def _truth():
    """The simulated robot: the nominal arm with the true gear errors (never given to the estimator)."""
    return ARM.with_family(StrainWave(values=tuple(TRUE.items())))


def _poses(n, seed):
    return np.random.default_rng(seed).uniform(-2.5, 2.5, (n, ARM.n_joints))


def _data(truth, q, sigma, seed):
    p = forward_kinematics(truth, q)[:, :3, 3]
    return Measurements(q, p + np.random.default_rng(seed).normal(0, sigma, p.shape))


def test_registration_refuses_a_second_kind_and_names_that_clash():
    with pytest.raises(
        ModelError, match=r"kind 'strain_wave' is already registered by .*test_plugin_family.StrainWave"
    ):

        @register_family
        class Again(StrainWave):
            pass

    with pytest.raises(ModelError, match=r"'gain\{i\}' clash with 'gain\{i\}' of family 'gains'"):

        @register_family
        class Scale(StrainWave):
            kind, patterns = "scale", ("gain{i}",)

    with pytest.raises(ModelError, match=r"'d\{i\}' of family 'rows'"):

        @register_family
        class Lengths(StrainWave):
            kind, patterns = "lengths", ("d{i}",)

    with pytest.raises(ModelError, match=r"'base_x' clash with 'base_x' of family 'frame'"):

        @register_family
        class Device(StrainWave):
            kind, patterns = "device", ("base_x",)


def test_the_family_joins_the_vector_and_its_groups():
    model = ARM.with_family(StrainWave())
    P = len(ARM.parameter_names)
    assert model.parameter_names[:P] == ARM.parameter_names  # the built-in names keep their places
    assert model.parameter_names[P:] == tuple(f"wave_{f}{i}" for i in range(1, 7) for f in "ab")
    assert model.parameter_units[P:] == ("rad",) * 12 and np.all(model.parameter_scales[P:] == 1e-3)
    assert select_names(model, "wave") == list(model.parameter_names[P:])
    assert select_names(model, "wave_a*") == [f"wave_a{i}" for i in range(1, 7)]
    assert set(select_names(model, "all")) >= set(model.parameter_names[P:])
    assert not set(select_names(model, "dh")) & set(model.parameter_names[P:])
    with pytest.raises(ModelError, match="has a parameter family 'strain_wave' already"):
        model.with_family(StrainWave())
    with pytest.raises(ModelError, match="family 'strain_wave' has no parameter.*wave_a9"):
        ARM.with_family(StrainWave(values=(("wave_a9", 1.0),)))
    with pytest.raises(ModelError, match="parameter 'theta1' is made by family 'rows' and by 'liar'"):
        ARM.with_family(Liar())  # registered with honest patterns, but it makes a row's name
    # with zero values the family changes nothing
    q = _poses(20, 1)
    np.testing.assert_array_equal(forward_kinematics(model, q), forward_kinematics(ARM, q))


def test_jacobian_columns_of_the_family_against_finite_differences():
    truth = _truth()
    space = ParameterSpace.from_model(truth)
    chain = compile_chain(truth, space)
    q = _poses(30, 2)
    phi = space.nominal + np.random.default_rng(3).normal(0, 1e-3, len(space))
    T, J = parameter_jacobian(chain, q, phi)
    cols = [space.index(n) for n in TRUE]
    h = 1e-6
    for c in cols:
        d = np.zeros(len(space))
        d[c] = h
        Tp, Tm = forward_kinematics(chain, q, phi + d), forward_kinematics(chain, q, phi - d)
        dp = (Tp[:, :3, 3] - Tm[:, :3, 3]) / (2 * h)
        dR = (Tp[:, :3, :3] - Tm[:, :3, :3]) / (2 * h) @ np.swapaxes(T[:, :3, :3], 1, 2)  # skew(w)
        w = np.stack([dR[:, 2, 1], dR[:, 0, 2], dR[:, 1, 0]], axis=1)
        np.testing.assert_allclose(J[:, :3, c], dp, atol=1e-7)
        np.testing.assert_allclose(J[:, 3:, c], w, atol=1e-7)
        assert np.abs(J[:, :3, c]).max() > 1e-4 and np.abs(J[:, 3:, c]).max() > 0.1  # not an empty column
    # the joint Jacobian takes the rate of the family's offset: d value / d reading = 1 + a cos q - b sin q
    _, Jq = joint_jacobian(truth, q)
    for k in range(ARM.n_joints):
        d = np.zeros_like(q)
        d[:, k] = h
        dp = (forward_kinematics(truth, q + d)[:, :3, 3] - forward_kinematics(truth, q - d)[:, :3, 3]) / (2 * h)
        np.testing.assert_allclose(Jq[:, :3, k], dp, atol=1e-7)
    assert not np.allclose(Jq, joint_jacobian(ARM, q)[1], atol=1e-5)  # the rate is not the plain arm's


def test_identify_recovers_the_gear_errors_of_the_simulated_truth():
    sigma = 2e-5
    data = _data(_truth(), _poses(150, 4), sigma, 5)
    model = ARM.with_family(StrainWave())  # the estimator's model: zero errors, a separate object
    res = identify(model, data, "wave")
    assert res.converged and sorted(res.names) == sorted(TRUE)
    err = np.asarray(res.identified) - np.array([TRUE[n] for n in res.names])
    std = np.sqrt(np.diag(res.covariance))
    assert np.all(np.abs(err) < 4 * std) and np.all(std < 1e-4), (err, std)
    assert 0.8 * sigma < res.rms_residual / np.sqrt(3) < 1.2 * sigma


@pytest.mark.slow
def test_calibrate_writes_a_result_that_reads_back_validates_and_reports(tmp_path):
    from robotcal.report import write_report

    sigma = 2e-5
    truth = _truth().with_parameters({"base_x": 0.3, "base_rz": 0.2, "tool_z": 0.01})
    data = _data(truth, _poses(160, 6), sigma, 7)
    c = calibrate(ARM.with_family(StrainWave()), data, "base,tool,wave", holdout=0.25, seed=0)
    got = c.calibrated.family("strain_wave")
    err = np.array([got.value(n) for n in TRUE]) - np.array(list(TRUE.values()))
    assert np.abs(err).max() < 1e-4, err  # 8e-4 rad amplitudes, to a tenth
    held = c.holdout.comparison
    assert held.after.rms < 0.1 * held.before.rms  # the gear errors were the error
    lo, hi = held.after.rms_ci95
    assert lo <= held.after.rms <= hi
    write_bundle(c, tmp_path / "res")
    bundle = read_bundle(tmp_path / "res")  # the robot file carries the family and its values
    back = bundle.calibrated.family("strain_wave")
    assert back.values == got.values
    other = _data(truth, _poses(60, 8), sigma, 9)
    v = validate(bundle, other)
    q = other.q
    assert np.abs(forward_kinematics(bundle.calibrated, q) - forward_kinematics(c.calibrated, q)).max() < 1e-12
    (b,) = v["blocks"]
    assert b["after_mm"]["rms"] < 0.2 * b["before_mm"]["rms"] and not v["worse_than_before"], v
    page = write_report(tmp_path / "res").read_text(encoding="utf-8")
    assert "wave_a1" in page and "wave_b6" in page


@pytest.mark.slow
def test_the_robot_file_round_trips_the_family_and_refuses_an_unknown_one(tmp_path):
    truth = _truth()
    save_model(truth, tmp_path / "arm.yaml")
    back = load_model(tmp_path / "arm.yaml")
    assert back.family("strain_wave").values == truth.family("strain_wave").values
    q = _poses(10, 10)
    np.testing.assert_array_equal(forward_kinematics(back, q), forward_kinematics(truth, q))
    # the command line has not imported the plug-in: exit 2, naming the family it cannot read
    cli = [str(Path(sys.executable).with_name("robotcal")), "poses", "--model", str(tmp_path / "arm.yaml")]
    run = subprocess.run(
        [*cli, "--count", "5", "--out", str(tmp_path / "p.csv")], capture_output=True, text=True, timeout=300
    )
    assert run.returncode == 2 and "arm.yaml: families[1]: unknown parameter family 'strain_wave'" in run.stderr
    assert "Traceback" not in run.stderr


@register_family
@dataclass(frozen=True)
class Probe(Family):
    """A probe's length along the tool's z axis: a motion after the tool transform."""

    kind = "probe"
    patterns = ("probe_length",)

    def params(self, model):
        return (Param(name="probe_length", unit="m", scale=1e-3, nominal=self.value("probe_length"), field="length"),)

    def motions(self, model, stage):
        return ((Motion(TRANS_Z, "length"), 0),) if stage == "tool" else ()


def test_a_family_of_link_motions_moves_the_tool_and_is_identified():
    q = _poses(40, 11)
    probe = ARM.with_family(Probe(values={"probe_length": 0.02}))
    longer = ARM.with_parameters({"tool_z": 0.02})  # the same point, by the tool frame's own family
    np.testing.assert_allclose(forward_kinematics(probe, q), forward_kinematics(longer, q), atol=1e-15)
    _, J = parameter_jacobian(probe, q)
    i, t = probe.parameter_index("probe_length"), probe.parameter_index("tool_z")
    np.testing.assert_allclose(J[:, :, i], J[:, :, t], atol=1e-15)  # the same motion, the same column
    res = identify(ARM.with_family(Probe()), _data(probe, q, 0.0, 0), "probe_length")
    assert abs(res.identified[0] - 0.02) < 1e-9
    assert probe.with_parameters({"probe_length": 0.03}).family("probe").value("probe_length") == 0.03

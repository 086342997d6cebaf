"""Compensation with compliance, end to end (issue 17, point 3), on the elastic as-built ``kuka-kr210``.

A 150 kg payload sags the elastic as-built arm by millimetres. It is measured (settled poses,
laser-tracker noise), calibrated with geometry plus compliance and with geometry alone, and
random reachable targets are compensated with each calibrated model; both sets of commands are
run on the simulated elastic arm, held by the position servo with the integral term on its
motor-side encoder. Compensation with compliance must reach at least 5 times closer than
compensation without it (the issue's target).
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("mujoco")

from robotcal import Measurements, forward_kinematics, identify  # noqa: E402
from robotcal.design import compensate  # noqa: E402
from robotcal.io import ServoSettings, load_builtin, load_builtin_as_built  # noqa: E402
from robotcal.kinematics import Payload, with_payload  # noqa: E402
from robotcal.simulation import PointPlan, Simulator, study  # noqa: E402

LOAD = Payload(150.0, (0.05, -0.02, 0.2))
SIGMA = 2e-5  # m per axis: a laser tracker's noise
SERVO = ServoSettings(bandwidth=5.0)  # stiffer servos settle the heavy arm sooner


def _tooled(model):
    """The measured point 0.28 m from the flange and off axis 6 (as in tests/test_elastic_sim.py)."""
    tool = np.array(model.tool)
    tool[:3, 3] = (0.12, 0.06, 0.25)
    return replace(model, tool=tool)


@pytest.fixture(scope="module")
def nominal():
    return _tooled(with_payload(load_builtin("kuka-kr210"), LOAD))  # the estimator's: c = 0, the known payload


def _measured(nominal, poses: int, seed: int):
    """The study of the elastic as-built arm (geometric errors too), its readings with tracker noise."""
    elastic = _tooled(with_payload(load_builtin_as_built("kuka-kr210"), LOAD))
    s = study(
        nominal,
        points=PointPlan(random=poses),
        errors=(5e-4, 5e-4),
        compliance=elastic.family("compliance"),
        seed=seed,
        servo=SERVO,
        date="2026-12-20T00:00:00+00:00",
    )
    noise = np.random.default_rng(seed + 1).normal(0, SIGMA, s.data.position.shape)
    return s.truth, Measurements(s.data.q, s.data.position + noise)


def _targets(truth, count: int, seed: int):
    """Tool positions the elastic truth reaches (its settled kinematics at random readings), m."""
    lim = truth.sampling_limits
    q = np.random.default_rng(seed).uniform(lim[:, 0], lim[:, 1], (count, truth.n_joints))
    return forward_kinematics(truth, q)[:, :3, 3]


def _both(nominal, data, truth, targets):
    """Compensations with geometry + compliance and with geometry alone, verified on the elastic truth."""
    sim = Simulator(truth, servo=SERVO)
    out = {}
    for blocks in ("all,compliance", "all"):
        res = identify(nominal, data, blocks)
        assert res.converged, blocks
        calibrated = res.calibrated_model(nominal)
        assert calibrated.family("compliance").payload == LOAD  # the payload reaches the IK
        out[blocks] = compensate(calibrated, targets, nominal=nominal, truth=sim, uncertainty=(nominal, res))
    return out["all,compliance"], out["all"]


def _check(with_c, without_c, count: int) -> tuple[float, float, float]:
    """The figures (mean compensated error with and without compliance, and of the nominal commands, mm),
    after the checks that hold for every run."""
    for c in (with_c, without_c):
        assert c.compensated.status == ("reached",) * count and c.nominal.status == ("reached",) * count
        v = c.verification
        assert v is not None and len(v.compared) == count
        s = v.steady_state
        # the integral term holds the motor side to 1e-9 rad; the tool then sits at the elastic
        # equilibrium of the exact command (not at the rigid pose: the sag is no controller error)
        assert s["max_joint_error"] <= 1e-9 and s["max_tool_error_m"] < 1e-8
        assert s["controller"] == "PD servo on the motor side of elastic joints and integral term"
        assert s["servo"]["gravity_compensation"] is False  # the springs carry the weight
    a, b = with_c.verification, without_c.verification
    np.testing.assert_array_equal(a.nominal_error, b.nominal_error)  # the same nominal commands
    return a.compensated_error.mean() * 1e3, b.compensated_error.mean() * 1e3, a.nominal_error.mean() * 1e3


@pytest.mark.slow
def test_compensation_with_compliance_reaches_five_times_closer(nominal):
    truth, data = _measured(nominal, poses=60, seed=3)
    targets = _targets(truth, 12, seed=11)
    with_c, without_c = _both(nominal, data, truth, targets)
    mean_c, mean_g, mean_nominal = _check(with_c, without_c, 12)
    assert mean_nominal > 1.0  # mm: geometric error and sag, uncompensated
    assert mean_g > 0.5  # mm: geometry alone cannot absorb the pose-dependent sag
    assert mean_c < 0.05  # mm: tens of microns, the calibration's uncertainty
    assert mean_g > 5 * mean_c, (mean_g, mean_c)
    # what is left with compliance is the identification's uncertainty (tracker noise, 60 poses)
    predicted = with_c.verification.to_dict()["predicted_rms_mm"]
    achieved = with_c.verification.to_dict()["compensated_mm"]["rms_mm"]
    assert 0.5 * predicted < achieved < 1.5 * predicted, (achieved, predicted)  # measured: 0.014 and 0.017 mm


@pytest.mark.study
def test_compensation_with_compliance_over_a_hundred_targets(nominal):
    truth, data = _measured(nominal, poses=110, seed=5)
    targets = _targets(truth, 100, seed=12)
    with_c, without_c = _both(nominal, data, truth, targets)
    mean_c, mean_g, _ = _check(with_c, without_c, 100)
    assert mean_g > 0.5 and mean_c < 0.05 and mean_g > 5 * mean_c, (mean_g, mean_c)


@pytest.mark.slow
def test_an_elastic_truth_model_is_simulated_without_gravity_compensation(nominal):
    """``truth=`` an elastic RobotModel (not a Simulator): the default servo leaves the weight on the
    springs (gravity compensation would lift it off them, and is refused), and the integral term holds."""
    truth = _tooled(with_payload(load_builtin_as_built("kuka-kr210"), LOAD))
    targets = _targets(truth, 2, seed=13)
    c = compensate(truth, targets, nominal=nominal, truth=truth, restarts=0)  # the truth as its own calibration
    v = c.verification
    assert v is not None and v.steady_state["servo"]["gravity_compensation"] is False
    assert v.compensated_error.max() < 1e-8  # m: IK to 1e-9 m, the hold to 1e-9 rad, the springs at equilibrium
    assert v.nominal_error.min() > 5e-4  # m: the rigid nominal model's commands are millimetres off


def _cli(*argv) -> int:
    from robotcal.apps.cli import main

    return main([str(a) for a in argv])


@pytest.mark.study  # three commands on the heavy arm; the library path is in the default suite
def test_robotcal_compensate_on_a_compliance_calibration(tmp_path, capsys):
    """simulate (elastic, payload) -> identify with and without compliance -> compensate --verify --truth:
    the payload reaches the IK through calibrated.yaml, the elastic truth is held without gravity
    compensation, and compensation with compliance reaches at least 5 times closer."""
    from robotcal.io import load_model

    d = tmp_path
    load = ["--payload", "150,0.05,0,0.2"]
    sim = ["simulate", "--model", "kuka-kr210", "--as-built", "--errors", "0.3,0.3", "--random", "60", *load]
    sim += [
        "--servo-bandwidth",
        "5",
        "--noise-mm",
        "0.02",
        "--seed",
        "2",
        "--out",
        d / "e.csv",
        "--truth",
        d / "t.yaml",
    ]
    assert _cli(*sim, "--quiet") == 0
    for params, out in (("all,compliance", "res"), ("all", "rigid")):
        idf = ["identify", "--model", "kuka-kr210", "--data", d / "e.csv", "--params", params, *load]
        assert _cli(*idf, "--out", d / out, "--quiet") == 0
    calibrated = load_model(d / "res" / "calibrated.yaml").family("compliance")
    assert calibrated.payload == Payload(150.0, (0.05, 0.0, 0.2)) and calibrated.value("c2") > 1e-7  # rad/(N m)
    truth = load_model(d / "t.yaml")
    p = _targets(truth, 6, seed=14) * 1e3
    (d / "targets.csv").write_text(
        "# units: length=mm\nx,y,z\n" + "".join(f"{a:.6f},{b:.6f},{c:.6f}\n" for a, b, c in p)
    )
    docs = {}
    for res in ("res", "rigid"):
        argv = ["compensate", "--result", d / res, "--targets", d / "targets.csv", "--verify", "--truth", d / "t.yaml"]
        assert _cli(*argv, "--out", d / f"c_{res}", "--quiet") == 0
        docs[res] = json.loads((d / f"c_{res}" / "result.json").read_text())
        assert docs[res]["status"] == ["reached"] * 6
        steady = docs[res]["verification"]["steady_state"]
        assert steady["servo"]["gravity_compensation"] is False and steady["max_joint_error"] <= 1e-9
        assert steady["max_tool_error_m"] < 1e-8  # from the elastic equilibrium at the command, not the rigid pose
    with_c, without_c = (docs[r]["verification"]["compensated_mm"]["mean_mm"] for r in ("res", "rigid"))
    assert docs["res"]["verification"]["nominal_mm"]["mean_mm"] > 1.0  # mm
    assert with_c < 0.05 and without_c > 5 * with_c, (with_c, without_c)
    # gravity compensation asked for on the elastic truth: refused, naming the option (exit 2)
    argv = ["compensate", "--result", d / "res", "--targets", d / "targets.csv", "--verify", "--truth", d / "t.yaml"]
    capsys.readouterr()
    assert _cli(*argv, "--gravity-compensation", "on", "--out", d / "c_on") == 2
    err = capsys.readouterr().err
    assert "--gravity-compensation on: --truth" in err and "has elastic joints" in err and "Traceback" not in err
    assert not (d / "c_on").exists()

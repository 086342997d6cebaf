"""The frame as data or as fact (``frame="known"|"fit"``), and the fallback to the frames-only model.

Issue 14, points 3 and 7: ``--frame known`` registers nothing and holds ``base_*``; data plainly not
in the base frame fail with exit 1 naming ``--frame fit``; the frames-only model is compared with the
nominal one; a calibrated model significantly worse than the frames-only one on the held-out poses is
replaced by it (``--no-fallback`` keeps it), and result.json, the console and the report say so.
"""

from __future__ import annotations

import inspect
import json
from dataclasses import replace

import numpy as np
import pytest

from conftest import measure, perturbed
from robotcal import load_builtin
from robotcal.apps.cli import cli_message, main
from robotcal.core import DataError, xyz_rpy_to_matrix
from robotcal.design import candidate_poses, select_from_trajectory
from robotcal.identification import identify
from robotcal.io import load_model, write_native
from robotcal.report import render_report
from robotcal.workflow import calibrate, position_errors, read_bundle, validate, write_bundle

PRIOR = "prior" in inspect.signature(identify).parameters
"""Whether identify has the estimated prior of issue 14 point 1 (the lead's, in parallel): without it the
noise floor holds d3 of the paper case at nominal, and the calibration is worse than nominal there."""


def _run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def _geometric(model) -> list[str]:
    """The robot's geometric parameters (no gains, no set-up)."""
    return [n for n in model.parameter_names if n not in model.gain_names]


def _rms_mm(e: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(e**2, axis=1)))) * 1e3


@pytest.fixture(scope="module")
def paper(tmp_path_factory):
    """The demo's case: the paper arm's 14 sine poses (MuJoCo, positions only, 0.05 mm) and the held-out trajectory."""
    from robotcal.apps.demo import DURATION_S, N_POSES, SAMPLE_DT_S, heldout_trajectory
    from robotcal.io import load_as_built, resolve_model_path
    from robotcal.simulation import Simulator, SineTrajectory

    nominal = load_builtin("paper-arm")
    sim = Simulator(load_as_built(resolve_model_path("paper-arm")))
    run = lambda traj: replace(sim.run(traj, DURATION_S, SAMPLE_DT_S), orientation=None)  # noqa: E731
    recorded = run(SineTrajectory.paper(7)).with_noise(5e-5, seed=1)
    held = run(heldout_trajectory(7)).with_noise(5e-5, seed=2)
    fit = recorded.subset(select_from_trajectory(nominal, recorded, N_POSES))
    folder = tmp_path_factory.mktemp("paper")
    write_native(folder / "p14.npz", fit, nominal)
    write_native(folder / "paper.npz", recorded, nominal)  # the whole trajectory: 101 samples
    write_native(folder / "held.npz", held, nominal)
    return nominal, fit, held, folder


@pytest.mark.slow
def test_known_frame_holds_the_base_and_registers_nothing(paper):
    nominal, fit, held, _ = paper
    c = calibrate(nominal, fit, "d*", holdout=0.0, frame="known")
    assert c.frame["rule"] == "known" and c.registered is False
    assert c.frame["held"] == [f"base_{f}" for f in ("x", "y", "z", "rx", "ry", "rz")]
    assert not any(n.startswith("base_") for n in c.result.names + c.before.names)
    np.testing.assert_array_equal(c.calibrated.base, nominal.base)  # the base frame is the data's: not moved
    np.testing.assert_array_equal(c.model.base, nominal.base)
    assert c.frame["check"]["passed"] and c.frame["check"]["residual_rms_mm"] < 0.2  # 0.05 mm noise per axis
    # with the frame fitted on these 14 poses, the frames-only model is off by several times the nominal one
    f = calibrate(nominal, fit, "d*", holdout=0.0, frame="fit")
    nominal_mm = _rms_mm(position_errors(nominal, None, held))
    assert _rms_mm(position_errors(f.before_model, None, held)) > 2.5 * nominal_mm
    assert _rms_mm(position_errors(c.before_model, None, held)) < 1.6 * nominal_mm
    # the calibrated model itself, every direction the data determine fitted, beats the nominal one
    free = {"noise_floor": False} if "noise_floor" in inspect.signature(identify).parameters else {}
    k = calibrate(nominal, fit, "d*", holdout=0.0, frame="known", **free)
    assert _rms_mm(position_errors(k.calibrated, None, held)) < 0.9 * nominal_mm


@pytest.mark.slow
def test_known_frame_from_the_command_line(paper, capsys):
    nominal, _, held, folder = paper
    out = folder / "known"
    code, text, err = _run(
        capsys, "identify", "--model", "paper-arm", "--data", folder / "p14.npz", "--params", "d*",
        "--frame", "known", "--holdout", "0", "--out", out,
    )  # fmt: skip
    assert code == 0, err
    text = " ".join(text.split())
    assert "Frame: --frame known" in text and "base_* held at nominal" in text
    doc = json.loads((out / "result.json").read_text())
    assert doc["frame"]["rule"] == "known" and doc["registration"]["registered"] is False
    assert doc["model_written"]["model"] == "calibrated"
    html = render_report(read_bundle(out))
    assert "Frame rule: <b>known</b>" in html and "Not registered: the data are in the robot's base frame" in html
    code, text, err = _run(capsys, "validate", "--result", out, "--data", folder / "held.npz")
    text = " ".join(text.split())
    assert "Frame: --frame known (the validation data are in the robot's base frame" in text
    v = json.loads((out / "validation.json").read_text())
    assert v["frame"] == {**v["frame"], "rule": "known", "result_rule": "known"}
    assert "Frame rule of the validation: <b>known</b>" in render_report(read_bundle(out))
    # the frames-only model of a known frame is the nominal one with the tool point fitted: near it
    nominal_mm = _rms_mm(position_errors(nominal, None, held))
    assert v["before_mm"]["rms"] < 1.6 * nominal_mm
    if PRIOR:  # the paper's case: calibrated from its 14 poses, better than the nominal robot
        assert v["after_mm"]["rms"] < 0.9 * nominal_mm
    else:
        pytest.xfail("the noise floor holds d3 at nominal (issue 14 point 1: the estimated prior)")


@pytest.mark.slow
def test_known_frame_on_the_paper_trajectory_beats_nominal(paper, capsys):
    """Finding 6 on the paper's whole trajectory (101 samples, 0.05 mm): with --frame fit these poses fix the
    device frame several times worse than the nominal model; with --frame known the calibration beats nominal."""
    nominal, _, held, folder = paper
    nominal_mm = _rms_mm(position_errors(nominal, None, held))
    figures = {}
    for rule in ("known", "fit"):
        out = folder / f"whole-{rule}"
        code, _, err = _run(
            capsys, "identify", "--model", "paper-arm", "--data", folder / "paper.npz", "--params", "d*",
            "--frame", rule, "--out", out, "--quiet",
        )  # fmt: skip
        assert code == 0, err
        code, _, err = _run(capsys, "validate", "--result", out, "--data", folder / "held.npz", "--quiet")
        v = json.loads((out / "validation.json").read_text())
        assert v["frame"]["rule"] == rule
        figures[rule] = (v["before_mm"]["rms"], v["after_mm"]["rms"])
    assert figures["known"][1] < 0.9 * nominal_mm  # today: 1.45 mm against 2.06 mm
    assert figures["fit"][0] > 2.0 * nominal_mm  # today: 7.5 mm, the frame these poses fix
    assert figures["known"][1] < 0.6 * figures["fit"][1]


@pytest.mark.slow
def test_known_frame_with_data_in_a_device_frame_exits_1(capsys, tmp_path):
    model = load_builtin("ur5e")
    q = candidate_poses(model, 30, seed=5)
    d = measure(model, q, 5e-5, 2)
    D = xyz_rpy_to_matrix(np.array([1.0, 0.2, 0.0]), np.radians([0.0, 0.0, 30.0]))
    write_native(tmp_path / "base.npz", d, model)
    write_native(tmp_path / "device.npz", replace(d, position=d.position @ D[:3, :3].T + D[:3, 3]), model)
    argv = ("identify", "--model", "ur5e", "--params", "joint_offsets", "--frame", "known")
    code, text, err = _run(capsys, *argv, "--data", tmp_path / "device.npz", "--out", tmp_path / "r1")
    assert code == 1
    assert "robotcal: error:" in err and "--frame fit" in err and "frame=" not in err
    doc = json.loads((tmp_path / "r1" / "result.json").read_text())
    check = doc["frame"]["check"]
    assert check["passed"] is False and check["residual_rms_mm"] > 100 and check["registered_rms_mm"] < 0.1
    # the same data in the base frame pass, and the device frame with --frame fit is registered
    code, _, err = _run(capsys, *argv, "--data", tmp_path / "base.npz", "--out", tmp_path / "r2")
    assert code == 0, err
    code, _, err = _run(
        capsys, "identify", "--model", "ur5e", "--params", "joint_offsets", "--data", tmp_path / "device.npz",
        "--out", tmp_path / "r3",
    )  # fmt: skip
    assert code == 0, err
    fitted = json.loads((tmp_path / "r3" / "result.json").read_text())["device_frame"]
    np.testing.assert_allclose(fitted["xyz_m"], [1.0, 0.2, 0.0], atol=1e-3)


def test_declared_noise_sets_the_known_frame_limit():
    model = load_builtin("ur5e")
    q = candidate_poses(model, 30, seed=5)
    d = measure(model, q, 5e-5, 2)
    shifted = replace(d, position=d.position + np.array([0.0, 0.0, 2e-4]))  # 0.2 mm: below 1 mm, above 10 sigma
    loose = calibrate(model, shifted, "joint_offsets", frame="known")
    assert loose.frame["check"]["passed"]  # no noise declared: the 1 mm limit
    tight = calibrate(model, shifted, "joint_offsets", frame="known", covariance=np.eye(3) * (1e-5) ** 2)
    assert tight.frame["check"]["limit_mm"] == pytest.approx(0.1)
    assert tight.frame_failed and "frame='fit'" in tight.frame["check"]["message"]
    assert any("frame='fit'" in w for w in tight.warnings)


def test_bad_frame_is_named():
    model = load_builtin("ur5e")
    d = measure(model, candidate_poses(model, 20, seed=1), 5e-5, 1)
    with pytest.raises(DataError, match=r"frame= must be 'fit' or 'known', got 'base'"):
        calibrate(model, d, "joint_offsets", frame="base")
    assert cli_message("calibrate with frame='fit'") == "calibrate with --frame fit"
    assert cli_message("pass fallback=False to write it") == "pass --no-fallback to write it"
    assert cli_message("holdout=False is no fraction") == "--holdout False is no fraction"


@pytest.fixture(scope="module")
def planted(tmp_path_factory):
    """The robot was changed after the fit poses: the held-out poses are of the nominal arm, the fit poses of an
    as-built one with 2 mm / 2 mrad errors. The calibration fits the as-built arm, so it is worse on the held-out
    poses than the frames-only (nominal) model: a gross systematic error on the held-out side only."""
    model = load_builtin("ur5e")
    truth = perturbed(model, np.random.default_rng(7), 2e-3, 2e-3, names=_geometric(model))
    q = candidate_poses(model, 40, seed=3)
    probe = calibrate(model, measure(model, q, 5e-5, 4), "joint_offsets", holdout=0.3, seed=0)
    held = np.asarray(probe.poses.held_out)
    d = measure(truth, q, 5e-5, 4)
    d = replace(
        d, position=np.where(np.isin(np.arange(len(q)), held)[:, None], measure(model, q, 5e-5, 4).position, d.position)
    )
    folder = tmp_path_factory.mktemp("planted")
    write_native(folder / "planted.npz", d, model)
    return model, d, held, folder


def test_fallback_to_the_frames_only_model(planted):
    model, d, held, _ = planted
    c = calibrate(model, d, "all", holdout=0.3, seed=0)
    assert sorted(c.poses.held_out) == sorted(held.tolist())  # the split the data were planted for
    assert c.holdout.verdict == "worse" and c.holdout.comparison.difference.ci95[0] > 0.5
    assert c.written["model"] == "frames-only" and c.written["fallback"] is True
    assert c.rejected is not None and len(c.rejected.names) > len(c.result.names)
    assert c.result is c.before  # what is written is the frames-only model
    np.testing.assert_array_equal(c.calibrated.parameters, c.before_model.parameters)
    assert any("frames-only model was written instead" in w and "fallback=False" in w for w in c.warnings)
    kept = calibrate(model, d, "all", holdout=0.3, seed=0, fallback=False)
    assert kept.written["model"] == "calibrated" and kept.rejected is None
    assert "written anyway (fallback=False)" in kept.written["reason"]
    # the kept calibration is the as-built arm's: far from the nominal parameters, unlike the fallback's
    moved = np.abs(kept.calibrated.parameters - model.parameters).max()
    assert moved > 1e-3 and np.abs(c.calibrated.parameters - model.parameters).max() < 1e-9


@pytest.mark.slow
def test_fallback_from_the_command_line_and_in_the_report(planted, capsys):
    model, _, _, folder = planted
    argv = ("identify", "--model", "ur5e", "--data", folder / "planted.npz", "--params", "all", "--holdout", "0.3")
    code, text, err = _run(capsys, *argv, "--out", folder / "fb")
    assert code == 0, err
    text = " ".join(text.split())  # the console wraps its lines
    assert "Model written: frames-only" in text and "pass --no-fallback to write the calibrated model" in text
    doc = json.loads((folder / "fb" / "result.json").read_text())
    assert doc["model_written"]["model"] == "frames-only"
    fb = load_model(folder / "fb" / "calibrated.yaml")
    assert fb.parameters.tolist() == load_model(folder / "fb" / "frames_only.yaml").parameters.tolist()
    html = render_report(read_bundle(folder / "fb"))
    assert "Model written: <b>frames-only</b>" in html and "Frame rule: <b>fit</b>" in html
    code, text, err = _run(capsys, *argv, "--no-fallback", "--out", folder / "nofb")
    assert code == 0, err
    text = " ".join(text.split())
    assert "Model written: calibrated" in text and "written anyway (--no-fallback)" in text
    # a result whose device frame was fitted cannot be validated in the base frame: exit 2, naming the options
    code, _, err = _run(
        capsys, "validate", "--result", folder / "fb", "--data", folder / "planted.npz", "--frame", "known"
    )
    assert code == 2 and "--frame known" in err and "--frame fit" in err and "Traceback" not in err
    kept = load_model(folder / "nofb" / "calibrated.yaml")
    assert np.abs(kept.parameters - model.parameters).max() > 1e-3


@pytest.mark.slow
def test_no_fallback_when_not_significant_or_better():
    model = load_builtin("ur5e")
    truth = perturbed(model, np.random.default_rng(2), names=_geometric(model))
    d = measure(truth, candidate_poses(model, 40, seed=8), 5e-5, 3)
    c = calibrate(model, d, "all", holdout=0.3, seed=1)
    assert c.holdout.verdict == "better" and c.written["model"] == "calibrated"
    assert "significantly better" in c.written["reason"] and c.rejected is None
    # the nominal robot itself: the calibration cannot beat the frames; kept, and said so
    n = measure(model, candidate_poses(model, 40, seed=8), 5e-5, 2)
    k = calibrate(model, n, "joint_offsets", holdout=0.3, seed=1)
    assert k.holdout.verdict == "not significant" and k.holdout.comparison.difference.ci95[0] < 0
    assert k.written["model"] == "calibrated" and "not significantly different" in k.written["reason"]
    assert k.rejected is None and not any("written instead" in w for w in k.warnings)


@pytest.mark.slow
def test_frames_worse_than_nominal_are_reported():
    """A tool point fitted on poses bunched in one corner, whose points carry a 1 mm offset (a device glitch),
    extrapolates worse than the nominal model to poses across the workspace: the result says so."""
    model = load_builtin("ur5e")
    q = candidate_poses(model, 40, seed=3)
    q[:, 0] = 0.3 + 1e-3 * np.arange(40)  # rows in the order of their values: pose k is row k
    probe = calibrate(model, measure(model, q, 5e-5, 4), "joint_offsets", holdout=0.3, seed=0, frame="known")
    held = np.isin(np.arange(40), probe.poses.held_out)
    cluster = q[0] + np.random.default_rng(1).normal(0, 0.05, (40, model.n_joints))
    cluster[:, 0] = q[:, 0]
    q = np.where(held[:, None], q, cluster)  # fit poses within ~3 degrees, held-out poses spread
    d = measure(model, q, 5e-5, 5)
    d = replace(d, position=d.position + np.where(held[:, None], 0.0, np.array([1e-3, 0.0, 0.0])))
    c = calibrate(model, d, "joint_offsets", holdout=0.3, seed=0, frame="known")
    assert np.isin(np.arange(40), c.poses.held_out).tolist() == held.tolist()
    cmp = c.frame["frames_vs_nominal"]
    assert cmp["nominal"] == "as given" and cmp["poses"] == int(held.sum())
    assert cmp["before_mm"]["rms"] == pytest.approx(
        _rms_mm(position_errors(model, None, d.subset(np.flatnonzero(held))))
    )
    assert cmp["verdict"] == "worse" and cmp["after_mm"]["rms"] > 5 * cmp["before_mm"]["rms"]
    assert any("frames fitted alone" in w and "worse than the nominal model" in w for w in c.warnings)
    # the same data without the glitch: the frames-only model is no worse than nominal, and nothing is said
    clean = calibrate(model, measure(model, q, 5e-5, 5), "joint_offsets", holdout=0.3, seed=0, frame="known")
    assert clean.frame["frames_vs_nominal"]["verdict"] != "worse"
    assert not any("frames fitted alone" in w for w in clean.warnings)


@pytest.mark.slow
def test_validate_frame_rule(tmp_path):
    """validate --frame: known, data in the base frame; fit, data in a device frame (the result's, or registered)."""
    model = load_builtin("ur5e")
    truth = perturbed(model, np.random.default_rng(4), names=_geometric(model))
    D = xyz_rpy_to_matrix(np.array([0.5, -0.3, 0.1]), np.radians([0.0, 10.0, 40.0]))
    in_device = lambda m: replace(m, position=m.position @ D[:3, :3].T + D[:3, 3])  # noqa: E731
    d = measure(truth, candidate_poses(model, 40, seed=6), 5e-5, 1)
    other = measure(truth, candidate_poses(model, 20, seed=9), 5e-5, 2)  # validation poses, in the base frame
    write_bundle(calibrate(model, d, "all", holdout=0.25, seed=0, frame="known"), tmp_path / "known")
    write_bundle(calibrate(model, in_device(d), "all", holdout=0.25, seed=0), tmp_path / "fit")
    known, fit = read_bundle(tmp_path / "known"), read_bundle(tmp_path / "fit")
    v = validate(known, other)  # the result's rule
    assert v["frame"]["rule"] == "known" and v["frame"]["result_rule"] == "known"
    assert v["blocks"][0]["after_mm"]["rms"] < 0.3 and not any("registered" in w for w in v["warnings"])
    # data of another set-up, in a device frame: registered on them (6 parameters), with a warning
    r = validate(known, in_device(other), frame="fit")
    assert r["frame"]["rule"] == "fit" and r["blocks"][0]["after_mm"]["rms"] < 0.3
    assert any("device frame was registered on these points" in w for w in r["warnings"])
    assert validate(known, in_device(other))["blocks"][0]["after_mm"]["rms"] > 100  # judged in the base frame
    f = validate(fit, in_device(other))
    assert f["frame"]["rule"] == "fit" and f["blocks"][0]["after_mm"]["rms"] < 0.3
    with pytest.raises(DataError, match=r"frame='known' says the validation data are in the robot's base frame"):
        validate(fit, other, frame="known")
    with pytest.raises(DataError, match="frame= must be"):
        validate(known, other, frame="nope")

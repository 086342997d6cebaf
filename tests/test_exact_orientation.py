"""Exact orientations beside noisy positions (issue 14, point 4): the fit and its predicted accuracy.

A simulator's orientations are exact (``Simulator.settle``: residuals at 1e-12 mrad). Each quantity's
noise is estimated over its own degrees of freedom (its equations less their leverages: the exact
orientations take those of the directions they fix), the whitened noise level is 1 once every
quantity is whitened by its own estimate, and the exact quantity is weighted at its floor and said to
be. Before, the noise level came out at 1/sqrt(2) (the exact residuals counted as half the noise
sample) and the predicted position std was 1.5 times below the achieved model error.

The figure of merit is the ratio of the achieved model error on held-out poses (calibrated against
the simulated truth, RMS) to the predicted one (``position_std``, RMS over the same poses).
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from robotcal import identify, load_builtin
from robotcal.design import candidate_poses, design_poses
from robotcal.identification import position_std
from robotcal.kinematics import forward_kinematics
from robotcal.measure import Measurements
from robotcal.simulation import as_built_truth, as_built_values

SIGMA_P, SIGMA_O = 5e-5, 1e-4  # m, rad


def _model_error_sq(calibrated, truth, q):
    """Mean squared tool-position error of ``calibrated`` against ``truth`` at ``q``, m^2."""
    e = forward_kinematics(calibrated, q)[:, :3, 3] - forward_kinematics(truth, q)[:, :3, 3]
    return float(np.mean(np.sum(e**2, axis=1)))


def test_exact_orientations_give_the_position_noise_and_a_sound_prediction():
    """One seed, forward-kinematics data: the position noise is the truth's (within 15 %), the whitened
    noise level 1 (not 0.707), every parameter of 6-DoF data fitted, the prediction within [0.75, 1.33]
    of the achieved model error, and the exact orientations stated in the warnings and result.json."""
    model = load_builtin("paper-arm")
    rng = np.random.default_rng(11)
    truth = model.with_parameters(as_built_values(model, rng, 1e-3, 1e-3))
    q = candidate_poses(model, 50, seed=11)
    T = forward_kinematics(truth, q)
    data = Measurements(q=q, position=T[:, :3, 3] + rng.normal(0, SIGMA_P, (50, 3)), orientation=T[:, :3, :3])
    res = identify(model, data, "all")
    six = identify(model, Measurements(q=q, position=T[:, :3, 3], orientation=T[:, :3, :3]), "all")
    assert res.converged and res.names == six.names  # what 6-DoF data determine, none dropped
    assert res.noise_sigma == 1.0 and abs(res.noise_sigmas["position"] / SIGMA_P - 1) < 0.15
    held = candidate_poses(model, 300, seed=12)
    actual = _model_error_sq(res.calibrated_model(model), truth, held)
    predicted = float(np.mean(position_std(model, res, held) ** 2))
    assert 0.75 < np.sqrt(actual / predicted) < 1.33, np.sqrt(actual / predicted)
    d = json.loads(json.dumps(res.to_dict()))
    assert d["exact_quantities"]["orientation"]["estimate"] < 1e-12
    assert d["exact_quantities"]["orientation"]["weighted_as"] == pytest.approx(1e-9)
    said = [w for w in res.warnings if w.startswith("orientation: residuals at")]
    assert said and "exact data" in said[0] and "position residuals alone" in said[0]


@pytest.mark.slow
def test_auto_does_not_leave_exact_orientations_misfit():
    """``parameters="auto"`` cross-validates the orientations too (in the positions' noise units): with exact
    ones it takes the set that fits them (34 parameters, orientation residuals at 1e-15 rad), where the
    positions alone chose 31 and left them misfit by 0.47 mrad (alpha5-7, which the positions barely see)."""
    from robotcal.workflow import calibrate

    model = load_builtin("paper-arm")
    poses = design_poses(model, candidate_poses(model, 600, seed=100), 50).q
    truth = as_built_truth(model, errors=(1e-3, 1e-3), seed=0)
    T = forward_kinematics(truth, poses)
    data = Measurements(q=poses, position=T[:, :3, 3], orientation=T[:, :3, :3]).with_noise(SIGMA_P, seed=1000)
    c = calibrate(model, data, seed=0)
    assert {"alpha5", "alpha6"} <= set(c.result.names) and len(c.result.names) == 34
    assert np.sqrt(np.mean(c.result.blocks[0].residuals[:, 3:] ** 2)) < 1e-12
    assert abs(c.result.noise_sigmas["position"] / SIGMA_P - 1) < 0.15


def _settled_ratio(model, seed, orientation_sigma, holdout_poses):
    """One seed of the reported case: the as-built paper-arm (1 mm, 1 mrad) settled in MuJoCo at 50 designed
    poses (exact orientations), 0.05 mm added to the positions (and ``orientation_sigma`` to the orientations),
    calibrated with the defaults: the achieved and the predicted mean squared model error on held-out poses."""
    from robotcal.simulation import Simulator
    from robotcal.workflow import calibrate

    truth = as_built_truth(model, errors=(1e-3, 1e-3), seed=seed)
    poses = design_poses(model, candidate_poses(model, 600, seed=100), 50).q
    data = Simulator(truth).settle(poses).with_noise(SIGMA_P, orientation_sigma=orientation_sigma, seed=1000 + seed)
    c = calibrate(model, data, seed=seed)
    assert c.result.converged and c.result.noise_sigma == 1.0
    actual = _model_error_sq(c.calibrated, truth, holdout_poses)
    predicted = float(np.mean(position_std(c.model, c.result, holdout_poses) ** 2))
    return actual, predicted


@pytest.mark.study  # five seeds of MuJoCo and a cross-validated calibration each, twice: make test-studies
@pytest.mark.parametrize("orientation_sigma", [0.0, SIGMA_O])
def test_predicted_accuracy_matches_the_achieved_one_over_seeds(orientation_sigma):
    """Pooled over five seeds, achieved over predicted RMS model error lies in [0.8, 1.25], with exact
    orientations (1.07 measured; 1.5 before) and with 0.1 mrad ones (1.06)."""
    model = load_builtin("paper-arm")
    held = candidate_poses(model, 300, seed=999)
    pairs = [_settled_ratio(model, seed, orientation_sigma, held) for seed in range(5)]
    ratio = np.sqrt(sum(a for a, _ in pairs) / sum(p for _, p in pairs))
    assert 0.8 <= ratio <= 1.25, ratio


@pytest.mark.pipeline  # MuJoCo and a calibration from the command line
def test_cli_exact_orientations_fit_every_parameter_and_say_so(tmp_path, capsys):
    """Issue 14 point 4's repro: ``simulate --orientation`` (``--noise-mrad`` 0) and ``identify --params all``
    exit 0 with all 30 ur5e parameters, the position noise at the truth's (within 20 %), a model error
    within 1.1 times the positions-only fit's, and the exact orientations stated on the console and in
    result.json."""
    from robotcal.apps.cli import main
    from robotcal.io import load_robot, read_measurements
    from robotcal.workflow import calibrate

    m, truth_file, out = tmp_path / "m.npz", tmp_path / "truth.yaml", tmp_path / "out"
    sim = ["simulate", "--model", "ur5e", "--random", "40", "--errors", "1,1", "--orientation"]
    assert main([*sim, "--noise-mm", "0.05", "--seed", "3", "--out", str(m), "--truth", str(truth_file)]) == 0
    capsys.readouterr()
    assert main(["identify", "--model", "ur5e", "--data", str(m), "--params", "all", "--out", str(out)]) == 0
    console = capsys.readouterr().out
    assert "orientation exact, weighted as" in " ".join(console.split())
    doc = json.loads((out / "result.json").read_text())
    assert doc["status"] == "converged" and len(doc["parameters"]) == 30
    assert abs(doc["noise_sigmas"]["position"] / SIGMA_P - 1) < 0.2
    assert doc["exact_quantities"]["orientation"]["estimate"] < 1e-12
    assert any(w.startswith("orientation: residuals at") for w in doc["warnings"])
    model, truth = load_builtin("ur5e"), load_robot(truth_file)
    held = candidate_poses(model, 300, seed=99)
    six = _model_error_sq(load_robot(out / "calibrated.yaml"), truth, held)
    data, _ = read_measurements(m, model)
    points = _model_error_sq(calibrate(model, replace(data, orientation=None), "all").calibrated, truth, held)
    assert np.sqrt(six) <= 1.1 * np.sqrt(points), (np.sqrt(six), np.sqrt(points))

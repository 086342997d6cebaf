"""Position and orientation rows each get their own noise scale, never pooled (issue 7, item 2).

Simulated tool positions (0.05 mm) with orientations recorded (0.2 mrad): the 95 % intervals
of the identified parameters must cover the truth 93-97 % of the time over 200 trials, and the
noise of each quantity is estimated on its own.
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import calibration_space, measure, perturbed, perturbed_vector
from robotcal import identify, load_builtin
from robotcal.design import candidate_poses

SIGMA_P, SIGMA_O = 5e-5, 2e-4  # m, rad


@pytest.mark.study  # a multi-seed study: make test-studies
def test_coverage_with_orientation_recorded_is_95_percent():
    model = load_builtin("ur5e")
    q = candidate_poses(model, 30, seed=4)
    names = identify(model, measure(model, q, orientation=True), "all").names  # what 6-DoF data determine
    phi = perturbed_vector(model, np.random.default_rng(3), names=names)  # errors in those: each is its own truth
    clean = measure(model.with_parameters(phi), q, orientation=True)
    inside, total, est_p, est_o = 0, 0, [], []
    for seed in range(200):
        data = clean.with_noise(SIGMA_P, orientation_sigma=SIGMA_O, seed=seed)
        res = identify(model, data, names)
        assert res.converged and res.quantities == ("position", "orientation") and res.names == names
        idx = [calibration_space(model).index(n) for n in res.names]
        inside += int(np.sum(np.abs(res.identified - phi[idx]) < 1.96 * res.std))
        total += len(idx)
        est_p.append(res.noise_sigmas["position"])
        est_o.append(res.noise_sigmas["orientation"])
    coverage = inside / total
    assert 0.93 <= coverage <= 0.97, coverage
    # each quantity's noise is estimated on its own, to a few per cent
    assert abs(np.median(est_p) / SIGMA_P - 1) < 0.05 and abs(np.median(est_o) / SIGMA_O - 1) < 0.05


def test_pooled_units_would_be_wrong():
    """The same data with the old pooling (one scale for metres and radians) mis-state the noise."""
    model = load_builtin("ur5e")
    truth = perturbed(model, np.random.default_rng(3))
    data = measure(truth, candidate_poses(model, 30, seed=4), orientation=True).with_noise(
        SIGMA_P, orientation_sigma=SIGMA_O, seed=0
    )
    own = identify(model, data, "all")
    pooled = identify(model, data, "all", weights=np.ones(6))  # relative weights given: one pooled scale
    assert own.noise_sigmas["orientation"] / own.noise_sigmas["position"] > 3
    assert abs(pooled.noise_sigmas["orientation"] - pooled.noise_sigmas["position"]) < 1e-12


@pytest.mark.slow
def test_auto_with_orientation_data_fits_the_tool_rotation():
    """With orientations measured, the frames that ``auto`` starts from are the whole tool frame,
    and a tool rotation error is recovered; with positions only it is invisible and not asked."""
    from dataclasses import replace

    from robotcal.core import xyz_rpy_to_matrix
    from robotcal.workflow import calibrate

    model = load_builtin("ur5e")
    truth = perturbed(model, np.random.default_rng(5), names=["theta2", "theta3"])
    truth = replace(truth, tool=np.array(truth.tool) @ xyz_rpy_to_matrix([0, 0, 0], [0.002, -0.001, 0.003]))
    q = candidate_poses(model, 30, seed=6)
    six = calibrate(model, measure(truth, q, orientation=True), "auto")
    assert {"tool_rx", "tool_ry", "tool_rz"} <= set(six.cv_curve[0]["parameters"])
    assert six.result.quantities == ("position", "orientation") and six.result.converged
    from robotcal import forward_kinematics

    qv = candidate_poses(model, 50, seed=7)  # tool orientations at other poses (tool_rz and theta6 are one)
    R_cal = forward_kinematics(six.calibrated, qv)[:, :3, :3]
    assert np.abs(R_cal - forward_kinematics(truth, qv)[:, :3, :3]).max() < 1e-9
    three = calibrate(model, replace(measure(truth, q, orientation=True), orientation=None), "auto")
    assert not any(n.startswith("tool_r") for n in three.cv_curve[0]["parameters"])

"""``parameters="auto"``: a larger set only when it is better by more than its uncertainty.

Issue 7, items 1 and 8: the UR5e with 20 poses at 0.5 mm of noise and errors in the joint
offsets only. Over 30 seeds ``auto`` converges every time and is never significantly worse
on the held-out poses than the frames-only (before) model.
"""

from __future__ import annotations

import numpy as np

from conftest import measure, perturbed
from robotcal import load_builtin
from robotcal.calibration import calibrate
from robotcal.design import candidate_poses
from robotcal.parameters import parameter_groups


def test_auto_is_never_significantly_worse_than_the_frames():
    model = load_builtin("ur5e")
    offsets = parameter_groups(model)["joint_offsets"]
    converged, worse, chose_more = 0, 0, 0
    for seed in range(30):
        rng = np.random.default_rng(seed)
        truth = perturbed(model, rng, names=offsets)
        data = measure(truth, candidate_poses(model, 20, seed=100 + seed), 5e-4, seed=200 + seed)
        c = calibrate(model, data, "auto", seed=seed)
        converged += c.result.converged
        before, after = c.heldout_errors
        d = np.sum(after**2, axis=1) - np.sum(before**2, axis=1)  # paired, per held-out pose
        worse += d.mean() > 2 * d.std(ddof=1) / np.sqrt(d.size)
        chose_more += len(c.result.names) > len(c.before.names)
        # the choice rule itself: the chosen set is within 2 standard errors of the best
        row = next(r for r in c.cv_curve if r["chosen"])
        assert row["excess_mse_mm2"] <= 2 * row["excess_se_mm2"] + 1e-12
    assert converged == 30 and worse == 0, (converged, worse)
    assert chose_more >= 1  # 1 mrad offsets are visible above 0.5 mm of noise in some seeds

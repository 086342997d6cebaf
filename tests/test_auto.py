"""``parameters="auto"``: a larger set only when it is better by more than its uncertainty.

Issue 7, items 1 and 8: the UR5e with 20 poses at 0.5 mm of noise and errors in the joint
offsets only. Over 30 seeds ``auto`` converges every time and is never significantly worse
on the held-out poses than the frames-only (before) model.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from conftest import measure, perturbed
from robotcal import load_builtin
from robotcal.design import candidate_poses
from robotcal.params import parameter_groups
from robotcal.workflow import calibrate


@pytest.mark.study  # a multi-seed study: make test-studies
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


@pytest.mark.study  # a multi-seed study (3 auto calibrations): make test-studies
def test_tool_point_on_the_last_axis_warns_only_when_it_means_something():
    """Issue 7, item 7: a marker 0.1 m along the flange axis, designed poses, 0.05 mm of noise.

    The fit sits at the noise floor; it must not report pairs correlated at 1.000 (each such
    pair is one combination). With the marker on the flange axis the poses see joint 5's row only
    weakly: the prior keeps it near nominal, and any amplified-noise warning names that row only.
    """
    from dataclasses import replace

    from robotcal.core import xyz_rpy_to_matrix
    from robotcal.design import design_poses

    model = load_builtin("ur5e")
    marker = xyz_rpy_to_matrix([0, 0, 0.1], [0, 0, 0])
    pointed = replace(model, tool=np.array(model.tool) @ marker)  # what `robotcal poses --marker 0,0,0.1` designs for
    q = design_poses(pointed, candidate_poses(pointed, 1000, seed=1), 40, "all").q
    for seed in range(3):
        truth = perturbed(model, np.random.default_rng(seed))
        truth = replace(truth, tool=np.array(truth.tool) @ marker)
        c = calibrate(model, measure(truth, q, 5e-5, seed=10 + seed), "auto", seed=seed)
        r = c.result
        assert r.converged
        assert not r.high_correlations(0.9995), r.high_correlations(0.9995)
        for w in (w for w in r.warnings if "amplified" in w):
            named = set(re.findall(r"(\w+) \(\d+x", w))
            assert named <= {"theta5", "d5", "a5", "alpha5"}, w
        rms_after = float(np.sqrt(np.mean(np.sum(c.heldout_errors[1] ** 2, axis=1))))
        assert rms_after < 1.5 * np.sqrt(3) * 5e-5, rms_after


@pytest.mark.slow
def test_auto_reaches_the_noise_floor_on_urdf_rows(tmp_path):
    """A URDF-style arm has seven parameters per joint, so the identifiable set is a small part
    of the candidates: ``auto`` must still try sets large enough to reach it (30 poses, 0.05 mm)."""
    from robotcal.io import read_urdf, urdf_string

    (tmp_path / "ur5e.urdf").write_text(urdf_string(load_builtin("ur5e")))
    model = read_urdf(tmp_path / "ur5e.urdf")
    assert all(j.convention == "urdf" for j in model.joints)
    truth = perturbed(model, np.random.default_rng(1))
    data = measure(truth, candidate_poses(model, 30, seed=2), 5e-5, seed=3)
    c = calibrate(model, data, "auto", seed=0)
    before, after = (float(np.sqrt(np.mean(np.sum(e**2, axis=1)))) for e in c.heldout_errors)
    assert c.result.converged and before > 1e-3
    assert max(r["count"] for r in c.cv_curve) >= 33  # sets that hold the identifiable ones were tried
    # within twice the noise floor: 22 fit poses cannot show the last few parameters significant
    assert after < 2 * np.sqrt(3) * 5e-5, (after, [(r["count"], r["cv_rms_mm"]) for r in c.cv_curve])

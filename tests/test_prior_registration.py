"""Issue 14, point 8: what the closed-form registration fixed, and no poses refine, is a note of the frame rule,
not a warning that the frame "is not identifiable"."""

from __future__ import annotations

import numpy as np

from robotcal import calibrate, load_builtin
from robotcal.core import rpy_to_matrix
from robotcal.design import candidate_poses
from robotcal.identification import without_fixed
from robotcal.identification._result import NEVER
from robotcal.kinematics import forward_kinematics
from robotcal.measure import Measurements
from robotcal.simulation import as_built_values


def test_without_fixed_keeps_the_other_held_parameters():
    w = f"{NEVER}d7, base_z, held at nominal (the base parameters stand for d1 + 1 base_z; a2 - 0.5 d7); other"
    assert without_fixed([w], ["base_z"]) == [
        f"{NEVER}d7, held at nominal (the base parameters stand for a2 - 0.5 d7); other"
    ]
    assert without_fixed([w, "x"], ["base_z", "d7"]) == ["other", "x"]
    only = f"{NEVER}tool_z, base_z, held at nominal (the base parameters stand for d1 + 1 base_z; d6 + 1 tool_z)"
    assert without_fixed([only, "y"], ["tool_z", "base_z"]) == ["y"]
    assert without_fixed([only], []) == [only]


def test_registered_frame_is_a_note_not_a_warning():
    model = load_builtin("ur5e")
    rng = np.random.default_rng(0)
    truth = model.with_parameters(as_built_values(model, rng, 1e-3, 1e-3))
    q = candidate_poses(model, 40, seed=0)
    D = np.eye(4)
    D[:3, :3], D[:3, 3] = rpy_to_matrix(np.array([0.1, -0.2, 0.3])), [0.5, -0.2, 0.1]
    p = forward_kinematics(truth, q)[:, :3, 3] @ D[:3, :3].T + D[:3, 3] + rng.normal(0, 5e-5, (40, 3))
    c = calibrate(model, Measurements(q=q, position=p), "all", seed=0)
    fixed = c.frame["fixed_by_registration"]
    assert "base_z" in fixed and set(fixed) <= set(c.result.unidentifiable)
    assert "fixed by the registration, not refined: " in c.frame["meaning"] and "d1 + 1 base_z" in c.frame["meaning"]
    assert not any(NEVER in w and "base_z" in w.split("stand for")[0] for w in c.warnings)
    assert c.to_dict()["frame"]["fixed_by_registration"] == fixed
    known = calibrate(model, Measurements(q=q, position=forward_kinematics(truth, q)[:, :3, 3]), "all", frame="known")
    assert "fixed_by_registration" not in known.frame  # nothing registered

"""The linearised cross-validation of ``parameters="auto"`` (robotcal.workflow._fastcv, issue 19 point 2).

Its fold scores are those of refitting every set on every fold, to the stated tolerances, on a small
problem; its choice is the refits' on the cases the other tests of ``auto`` check; options it does not
represent (a robust loss, weights) refit, and each row of ``cv_curve`` says how it was found.
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import measure, perturbed
from robotcal import load_builtin
from robotcal.design import candidate_poses
from robotcal.identification import register
from robotcal.workflow import _auto, _fastcv, calibrate
from robotcal.workflow._frame import _frame_names


@pytest.fixture(scope="module")
def small():
    """A UR5e with 1 mm / 1 mrad errors everywhere, 30 poses, 0.05 mm of noise, registered; its candidate sets."""
    model = load_builtin("ur5e")
    truth = perturbed(model, np.random.default_rng(4))
    data = measure(truth, candidate_poses(model, 30, seed=5), 5e-5, seed=6)
    start = register(model, data).apply(model)
    frames, held = _frame_names(start, False, False)
    return start, data, _auto.candidate_sets(start, data, frames, held)


def _fold_rms(start, data, sets, prior):
    """Per set: (exact enough, linearised RMS, refitted RMS, largest per-pose difference / refitted RMS), m."""
    lin, exact = _fastcv.linearise(start, data, sets, {"prior": prior})
    fast, _ = _fastcv.fold_errors(lin, _auto._folds(data, 5, 0))
    out = []
    for names, sq, ok in zip(sets, fast, exact):
        ref = _auto._cv_errors(start, data, names, 5, 0, prior=prior)[0]  # each fold refitted from the start
        rms = float(np.sqrt(ref.mean()))
        out.append((ok, float(np.sqrt(sq.mean())), rms, float(np.max(np.abs(np.sqrt(sq) - np.sqrt(ref)))) / rms))
    return out


@pytest.mark.slow  # 16 sets x 5 folds refitted: about 2 s
@pytest.mark.parametrize(("prior", "rms_tol", "pose_tol"), [("off", 3e-3, 2e-2), ("estimated", 4e-2, 0.4)])
def test_linearised_fold_scores_equal_the_refits(small, prior, rms_tol, pose_tol):
    """Without a prior the linearised folds reproduce the refits to the linearisation (measured: each set's
    cross-validated RMS within 1.6e-3, each pose's error within 1 % of the RMS). With the estimated prior,
    each fold estimates its factors once, on the largest set, where each refit estimates its own: the
    largest set's RMS within 8e-5 measured, the others' within 2.1e-2, a pose within 26 % of the RMS.
    Sets the linearisation does not predict within 2 % are refitted by auto (their rows say ``refit``): the
    largest and the smallest are not among them here."""
    start, data, sets = small
    rows = _fold_rms(start, data, sets, prior)
    assert rows[0][0] and rows[-1][0], [r[0] for r in rows]
    assert abs(rows[-1][1] / rows[-1][2] - 1) < 1e-3, rows[-1]
    for ok, fast, ref, pose in rows:
        if ok:
            assert abs(fast / ref - 1) < rms_tol and pose < pose_tol, (prior, fast, ref, pose)
    # the curve falls from the frames' 4.6 mm to the noise floor (0.1 mm): the scores are not flat
    assert rows[0][2] > 20 * rows[-1][2]


def _auto_rows(model, data, fast, monkeypatch, **kw):
    monkeypatch.setattr(_auto, "FAST_CV", fast)
    c = calibrate(model, data, "auto", **kw)
    return c.cv_curve, list(c.result.names)


@pytest.mark.slow  # each case cross-validated twice, once with refits (about 2 s each)
@pytest.mark.parametrize("case", ["urdf", "orientation"])
def test_the_choice_is_the_refits(case, tmp_path, monkeypatch):
    """The URDF rows of test_auto.py and the orientation data of test_quantities.py: the same set chosen, the
    same parameters fitted, every row linearised."""
    from dataclasses import replace

    from robotcal.core import xyz_rpy_to_matrix
    from robotcal.io import read_urdf, urdf_string

    if case == "urdf":
        (tmp_path / "ur5e.urdf").write_text(urdf_string(load_builtin("ur5e")))
        model = read_urdf(tmp_path / "ur5e.urdf")
        data = measure(perturbed(model, np.random.default_rng(1)), candidate_poses(model, 30, seed=2), 5e-5, seed=3)
    else:
        model = load_builtin("ur5e")
        truth = perturbed(model, np.random.default_rng(5), names=["theta2", "theta3"])
        truth = replace(truth, tool=np.array(truth.tool) @ xyz_rpy_to_matrix([0, 0, 0], [0.002, -0.001, 0.003]))
        data = measure(truth, candidate_poses(model, 30, seed=6), orientation=True)
    fast, names = _auto_rows(model, data, True, monkeypatch, seed=0)
    refit, refit_names = _auto_rows(model, data, False, monkeypatch, seed=0)
    assert [r["count"] for r in fast] == [r["count"] for r in refit]
    assert [r["chosen"] for r in fast] == [r["chosen"] for r in refit] and names == refit_names
    assert {r["method"] for r in fast} == {"linearised"} and {r["method"] for r in refit} == {"refit"}


@pytest.mark.parametrize(
    ("opts", "applies"),
    [({}, True), ({"prior": "off", "method": "lm"}, True), ({"loss": "huber"}, False),
     ({"weights": [1, 1, 1]}, False), ({"unidentifiable": "error"}, False), ({"initial": [0.0]}, False)],
)  # fmt: skip
def test_options_the_linearisation_does_not_represent_refit(opts, applies):
    assert _fastcv.linear_applies(opts) is applies


@pytest.mark.slow  # auto with refits: about 1.5 s
def test_a_robust_loss_refits_and_says_so(small, monkeypatch):
    start, data, _ = small
    c = calibrate(load_builtin("ur5e"), data, "auto", loss="huber", seed=0)
    assert c.cv_curve and {r["method"] for r in c.cv_curve} == {"refit"}
    assert all(r["method"] == "refit" for r in c.to_dict()["cv_curve"])

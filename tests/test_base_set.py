"""The base set follows the solution, both ways: noise-free fits of every built-in arm converge.

Issue 7, item 1: noise-free data of every built-in arm, with errors in d only, in the joint
offsets only, and in everything, must end ``converged`` with exit status 0 and a held-out
error below 1e-9 m, under ``--params auto`` and ``--params all``; the CLI and the Python API
agree on the same data.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import measure, perturbed
from robotcal import identify, load_builtin
from robotcal.apps.cli import main
from robotcal.design import candidate_poses
from robotcal.io import write_native
from robotcal.params import parameter_groups

ARMS = ["paper-arm", "franka-panda", "kuka-iiwa14", "ur5e"]
ERRORS = {"d": "d*", "offsets": "joint_offsets", "all": "all"}


def _truth(model, kind: str, seed: int):
    names = {
        "all": None,
        "offsets": parameter_groups(model)["joint_offsets"],
        "d": [n for n in model.parameter_names if n.startswith("d") and n[1:].isdigit()],
    }[kind]
    return perturbed(model, np.random.default_rng(seed), names=names)


@pytest.mark.slow
@pytest.mark.parametrize("arm", ARMS)
@pytest.mark.parametrize(
    # errors in everything: make test-fast too; in d or the offsets only: not in make test-fast (12 CLI fits in all)
    "kind",
    [k if k == "all" else pytest.param(k, marks=pytest.mark.pipeline) for k in ERRORS],
)
def test_noise_free_fits_of_every_builtin_arm_converge(tmp_path, capsys, arm, kind):
    model = load_builtin(arm)
    truth = _truth(model, kind, seed=len(arm) + len(kind))
    q = candidate_poses(model, 48, seed=7)
    write_native(tmp_path / "m.npz", measure(truth, q), model)
    for params in ("auto", "all"):
        out = tmp_path / params
        code = main(
            [
                "identify",
                "--model",
                arm,
                "--data",
                str(tmp_path / "m.npz"),
                "--params",
                params,
                "--out",
                str(out),
                "--quiet",
            ]
        )
        s = json.loads((out / "result.json").read_text())
        assert code == 0 and s["status"] == "converged", (params, s["message"], s["warnings"])
        assert s["holdout"]["count"] >= 10
        # held-out error in mm: below 1e-9 m
        assert s["holdout"]["after_mm"]["max"] < 1e-6, (params, s["holdout"]["after_mm"])
    capsys.readouterr()


@pytest.mark.slow
def test_cli_and_python_agree_without_a_device_frame(tmp_path):
    """Data in the robot's base frame: the CLI's registration must not make the problem worse."""
    model = load_builtin("kuka-iiwa14")
    truth = perturbed(model, np.random.default_rng(5), names=parameter_groups(model)["dh"])
    q = candidate_poses(model, 100, seed=8)
    data = measure(truth, q, 2e-5, seed=9)
    write_native(tmp_path / "m.npz", data, model)
    py = identify(model, data, "dh")
    assert (
        main(
            [
                "identify",
                "--model",
                "kuka-iiwa14",
                "--data",
                str(tmp_path / "m.npz"),
                "--params",
                "dh",
                "--holdout",
                "0",
                "--out",
                str(tmp_path / "r"),
                "--quiet",
            ]
        )
        == 0
    )
    s = json.loads((tmp_path / "r" / "result.json").read_text())
    assert py.converged and s["status"] == "converged"
    qv = candidate_poses(model, 200, seed=10)
    truth_v = measure(truth, qv).position
    from robotcal import forward_kinematics, load_model

    err_py = np.linalg.norm(forward_kinematics(py.calibrated_model(model), qv)[:, :3, 3] - truth_v, axis=1)
    cal = load_model(tmp_path / "r" / "calibrated.yaml")
    err_cli = np.linalg.norm(forward_kinematics(cal, qv)[:, :3, 3] - truth_v, axis=1)
    rms = lambda e: float(np.sqrt(np.mean(e**2)))  # noqa: E731
    # at 0.02 mm of noise both are a few hundredths of a millimetre off, and the CLI no worse
    assert rms(err_py) < 1e-4 and rms(err_cli) < 1.5 * rms(err_py) + 1e-5, (rms(err_py), rms(err_cli))


def test_strict_names_only_the_asked_parameters_not_the_frames_fitted_along():
    """With ``unidentifiable="error"`` the frames that registration estimated are nuisance
    parameters: ``d1`` against ``base_z`` is no reason to refuse ``joint_offsets``; the tool
    point on the last axis (theta7 invisible) is."""
    from robotcal.core import IdentifiabilityError
    from robotcal.workflow import calibrate

    model = load_builtin("kuka-iiwa14")
    truth = _truth(model, "offsets", seed=3)
    data = measure(truth, candidate_poses(model, 40, seed=4))
    with pytest.raises(IdentifiabilityError, match=r"cannot determine theta7 \("):
        calibrate(model, data, "joint_offsets", unidentifiable="error")
    c = calibrate(model, data, "joint_offsets,-theta7", unidentifiable="error")
    assert c.result.converged and c.holdout.comparison.after.max < 1e-6

"""Pose design: DETMAX optimality, the paper's poses against designed ones, the CLI."""

from __future__ import annotations

import numpy as np
import pytest

from robotcal import identify, load_builtin, load_builtin_as_built
from robotcal.apps.cli import main
from robotcal.apps.demo import DURATION_S, SAMPLE_DT_S
from robotcal.core import DataError
from robotcal.design import CRITERIA, candidate_poses, design_poses, filter_candidates, select_from_trajectory
from robotcal.design._poses import _criterion_values
from robotcal.kinematics import parameter_jacobian
from robotcal.params import select_parameters
from robotcal.simulation import Simulator, SineTrajectory


def _information(model, q, names):
    idx = [model.parameter_index(n) for n in names]
    _, J = parameter_jacobian(model, q)
    A = J[:, :3][:, :, idx] * model.parameter_scales[idx]
    return np.einsum("cdi,cdj->cij", A, A)


@pytest.mark.slow
@pytest.mark.parametrize("criterion", CRITERIA)
def test_no_single_swap_improves_the_design(criterion):
    model = load_builtin("paper-arm")
    pool = candidate_poses(model, 60, seed=5)
    plan = design_poses(model, pool, 8, "d*", criterion=criterion)
    assert plan.value >= plan.greedy_value * (1 - 1e-9)
    G = _information(model, pool, plan.names)
    chosen = list(plan.indices)
    M = G[chosen].sum(axis=0)
    best = float(_criterion_values(M, criterion, 8))
    for i in range(8):
        for c in set(range(60)) - set(chosen):
            trial = M - G[chosen[i]] + G[c]
            assert float(_criterion_values(trial, criterion, 8)) <= best + 1e-9 * abs(best)
    assert plan.observability[criterion] == pytest.approx(plan.value)
    assert plan.names == plan.to_dict()["parameters"] and not hasattr(plan, "parameters")


def test_design_is_reproducible_and_sized():
    model = load_builtin("ur5e")
    a = design_poses(model, candidate_poses(model, 300, seed=1), 20, "all")
    b = design_poses(model, candidate_poses(model, 300, seed=1), 20, "all")
    np.testing.assert_array_equal(a.q, b.q)
    assert a.q.shape == (20, 6) and len(set(a.indices.tolist())) == 20
    assert "tool_rx" in a.unidentifiable  # positions never see the tool's rotation


@pytest.mark.slow
def test_designed_poses_beat_the_paper_poses_tenfold():
    """The paper's 14 sine poses against 14 designed poses, same noise (0.05 mm), 10 seeds."""
    design, truth = load_builtin("paper-arm"), load_builtin_as_built("paper-arm")
    sim = Simulator(truth)
    recorded = sim.run(SineTrajectory.paper(7), DURATION_S, SAMPLE_DT_S)
    paper = recorded.subset(select_from_trajectory(design, recorded, 14))
    plan = design_poses(design, candidate_poses(design, 2000, seed=0), 14, "d*")
    designed = sim.settle(plan.q)
    idx = select_parameters(design, "d*")
    errors = {"paper": [], "designed": []}
    for seed in range(10):
        for label, data in (("paper", paper), ("designed", designed)):
            res = identify(design, data.with_noise(5e-5, seed=seed), "d*", prior="off")  # all seven, as the demo
            errors[label].append(np.sqrt(np.mean((res.identified - truth.parameters[idx]) ** 2)))
    ratio = np.mean(errors["paper"]) / np.mean(errors["designed"])
    assert ratio >= 10, ratio


def test_singular_pools_are_refused():
    model = load_builtin("paper-arm")
    with pytest.raises(DataError, match="every one of the 5 candidate poses is near-singular"):
        filter_candidates(model, np.zeros((5, 7)))  # arm hanging straight: all axes aligned
    from dataclasses import replace

    from robotcal.model import RobotModel

    tight = RobotModel(model.name, tuple(replace(j, limits=(-1e-4, 1e-4)) for j in model.joints))
    with pytest.raises(DataError, match="away from singularities"):
        candidate_poses(tight, 10, seed=0)
    with pytest.raises(DataError, match="unknown criterion 'O9'"):
        design_poses(model, candidate_poses(model, 20, seed=0), 5, "d*", criterion="O9")
    with pytest.raises(DataError, match="cannot choose 30 poses from a pool of 20"):
        design_poses(model, candidate_poses(model, 20, seed=0), 30, "d*")


@pytest.mark.slow
def test_cli_poses_writes_a_reproducible_csv(tmp_path, capsys):
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    for out in (a, b):
        assert (
            main(
                [
                    "poses",
                    "--model",
                    "franka-panda",
                    "--count",
                    "12",
                    "--candidates",
                    "400",
                    "--seed",
                    "3",
                    "--params",
                    "dh",
                    "--out",
                    str(out),
                    "--quiet",
                ]
            )
            == 0
        )
    assert a.read_bytes() == b.read_bytes()
    lines = a.read_text().splitlines()
    assert lines[0].startswith("# robotcal poses: model=franka-panda count=12 criterion=O1")
    assert lines[1] == "# units: angle=rad length=m"
    assert lines[2].split(",") == list(load_builtin("franka-panda").joint_names)
    q = np.array([[float(v) for v in l.split(",")] for l in lines[3:]])
    assert q.shape == (12, 7)
    lim = load_builtin("franka-panda").joint_limits
    assert np.all((q >= lim[:, 0]) & (q <= lim[:, 1]))
    assert (
        main(
            [
                "poses",
                "--model",
                "franka-panda",
                "--count",
                "12",
                "--candidates",
                "400",
                "--seed",
                "3",
                "--params",
                "dh",
                "--angle-unit",
                "deg",
                "--out",
                str(tmp_path / "deg.csv"),
                "--quiet",
            ]
        )
        == 0
    )
    qd = np.loadtxt(tmp_path / "deg.csv", delimiter=",", skiprows=3)
    np.testing.assert_allclose(np.radians(qd), q, atol=1e-9)
    code = main(["poses", "--model", "nope", "--count", "3", "--out", str(tmp_path / "x.csv"), "--quiet"])
    assert code == 2 and "unknown model 'nope'" in capsys.readouterr().err
    assert not (tmp_path / "x.csv").exists()

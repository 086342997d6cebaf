"""The paper reproduced end to end, through the command line."""

from __future__ import annotations

import json

import numpy as np
import pytest

from robotcal.apps.cli import main

AS_BUILT = [0.0028, 0.0002, 0.3636, 0.0015, 0.2650, 0.0015, 0.0005]


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    out = tmp_path_factory.mktemp("clean")
    assert main(["demo", "--out", str(out), "--quiet"]) == 0
    return out, json.loads((out / "identified.json").read_text())


@pytest.mark.slow
def test_noise_free_demo_recovers_the_as_built_arm(clean):
    out, s = clean
    assert s["model"] == "paper-arm" and s["status"] == "converged"
    assert s["iterations"] <= 10
    names = [p["name"] for p in s["parameters"]]
    assert names == [f"d{i}" for i in range(1, 8)]
    identified = np.array([p["identified"] for p in s["parameters"]])
    np.testing.assert_allclose(identified, AS_BUILT, atol=1e-6, rtol=0)
    np.testing.assert_allclose([p["initial"] for p in s["parameters"]], [0, 0, 0.3605, 0, 0.265, 0, 0])
    np.testing.assert_allclose([p["truth"] for p in s["parameters"]], AS_BUILT)
    v = s["validation"]
    assert v["rms_after_mm"] < 0.001 and v["max_after_mm"] < 0.001
    # the nominal model is millimetres off the as-built arm, on both trajectories
    assert v["rms_before_mm"] > 1.0
    assert v["trajectories"]["paper"]["rms_after_mm"] < 0.001
    assert v["trajectories"]["paper"]["rms_before_mm"] > 1.0
    # noise-free runs still compare pose sets, at 0.05 mm
    assert s["pose_design"]["noise_mm"] == 0.05
    assert s["poses"]["count"] == 14 and min(s["poses"]["sigma_min_m_per_rad"]) >= 0.05
    assert len(s["singular_values"]) == 7
    # the servos lag: the measured angles are the simulator's state, not the commands
    assert s["measurement"]["tracking_error_max_mrad"] > 1.0


@pytest.mark.slow
def test_demo_writes_table3_and_figures(clean):
    out, _ = clean
    table = (out / "table3.md").read_text()
    assert "| identified | 0.0028 | 0.0002 | 0.3636 | 0.0015 | 0.2650 | 0.0015 | 0.0005 |" in table
    assert "| initial | 0.0000 | 0.0000 | 0.3605 | 0.0000 | 0.2650 | 0.0000 | 0.0000 |" in table
    for name in ("validation_paper.png", "validation_heldout.png", "convergence.png"):
        data = (out / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


@pytest.mark.study  # two noisy demos (a whole pipeline each): make test-studies
def test_noisy_demo_is_honest_and_reproducible(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["demo", "--out", str(a), "--noise-mm", "0.05", "--seed", "0", "--quiet"]) == 0
    assert main(["demo", "--out", str(b), "--noise-mm", "0.05", "--seed", "0", "--quiet"]) == 0
    assert (a / "identified.json").read_bytes() == (b / "identified.json").read_bytes()
    s = json.loads((a / "identified.json").read_text())
    v = s["validation"]
    assert v["trajectory"] == "heldout"
    # the identified model beats the nominal model on the held-out trajectory...
    assert v["rms_after_mm"] < v["rms_before_mm"]
    # ...but not below the noise floor, which the summary states
    assert v["noise_floor_rms_mm"] == pytest.approx(np.sqrt(3) * 0.05)
    assert v["rms_after_mm"] > 0.5 * v["noise_floor_rms_mm"]
    # the standard errors are honest: errors against the truth are a few std at most
    errs = np.array([p["error"] for p in s["parameters"]])
    stds = np.array([p["std"] for p in s["parameters"]])
    assert np.all(np.abs(errs) < 4 * stds)
    # the paper's poses are badly conditioned and the summary says so
    assert s["condition_number"] > 100 and any("poorly" in w for w in s["warnings"])
    # beyond the paper: its 14 sine poses against 14 designed poses at the same noise
    pdz = s["pose_design"]
    assert pdz["noise_mm"] == 0.05
    for key in ("paper_poses", "designed_poses"):
        assert {"param_rms_error_mm", "holdout_rms_mm", "condition_number", "O1"} <= set(pdz[key])
        assert pdz[key]["poses"] == 14
    assert pdz["designed_poses"]["param_rms_error_mm"] * 10 <= pdz["paper_poses"]["param_rms_error_mm"]
    assert pdz["designed_poses"]["holdout_rms_mm"] < pdz["paper_poses"]["holdout_rms_mm"]
    assert pdz["designed_poses"]["condition_number"] < 10 < pdz["paper_poses"]["condition_number"]
    assert pdz["designed_poses"]["O1"] > pdz["paper_poses"]["O1"]
    assert (a / "accuracy_map.png").stat().st_size > 10_000
    c = tmp_path / "c"
    assert main(["demo", "--out", str(c), "--noise-mm", "0.05", "--seed", "1", "--quiet"]) == 0
    assert (c / "identified.json").read_bytes() != (a / "identified.json").read_bytes()


def test_json_output_and_models(capsys):
    assert main(["models", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert any(r["name"] == "paper-arm" and r["joints"] == 7 and r["convention"] == "mdh" for r in rows)
    assert main(["models"]) == 0
    assert "paper-arm" in capsys.readouterr().out

"""SIGKILL during the writing of a result folder: always the old complete result or the new one."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import measure, perturbed
from robotcal import load_builtin
from robotcal.design._poses import candidate_poses
from robotcal.io._datafiles import write_native

TRIALS = 50


@pytest.mark.skipif(not hasattr(os, "fork"), reason="the harness forks")
def test_identify_killed_while_writing_leaves_old_or_new_result(tmp_path):
    model = load_builtin("ur5e")
    data = measure(perturbed(model, np.random.default_rng(1)), candidate_poses(model, 16, seed=2), 5e-5, 3)
    write_native(tmp_path / "m.npz", data, model)
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    env["PYTHONPATH"] = os.pathsep.join([str(Path(__file__).parent), env.get("PYTHONPATH", "")])
    run = subprocess.run(
        [
            sys.executable,
            str(Path(__file__).parent / "kill_harness.py"),
            str(tmp_path / "res"),
            str(tmp_path / "m.npz"),
            "ur5e",
            str(TRIALS),
            "7",
        ],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
    )
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-3000:]
    lines = [json.loads(l) for l in run.stdout.splitlines()]
    trials, final = lines[:-1], lines[-1]
    assert len(trials) == TRIALS
    states = [t["state"] for t in trials]
    assert set(states) <= {"old", "new"}, [t for t in trials if t["state"] not in ("old", "new")]
    assert states.count("old") >= 5 and states.count("new") >= 2, states  # kills landed before and after the swap
    assert all(t["stray"] == [] for t in trials)  # never a temporary file inside the result folder
    assert final["final_exit"] == 0 and final["final_seed"] == 3000 and final["left"] == []

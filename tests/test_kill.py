"""SIGKILL while identify, validate, report or simulate writes: always the old complete output or the new one."""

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
from robotcal.design import candidate_poses
from robotcal.io import write_native

TRIALS = {"identify": 30, "validate": 15, "report": 8, "simulate": 8}
"""Kills per command (a report draws its figures and simulate runs MuJoCo for each, so fewer)."""


@pytest.mark.skipif(not hasattr(os, "fork"), reason="the harness forks")
@pytest.mark.parametrize(
    # 30 to 8 kills each (a fault-injection study, make test-studies); test_folders.py injects a fault at every
    # write step of identify in make test
    "command",
    [pytest.param(c, marks=pytest.mark.study) for c in ("identify", "validate", "report", "simulate")],
)
def test_killed_while_writing_leaves_old_or_new_output(tmp_path, command):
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
            str(TRIALS[command]),
            "7",
            command,
        ],
        capture_output=True,
        text=True,
        timeout=900,
        env=env,
    )
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-3000:]
    lines = [json.loads(l) for l in run.stdout.splitlines()]
    trials, final = lines[:-1], lines[-1]
    assert len(trials) == TRIALS[command]
    states = [t["state"] for t in trials]
    assert set(states) <= {"old", "new"}, [t for t in trials if t["state"] not in ("old", "new")]
    n = TRIALS[command]
    assert states.count("old") >= max(1, n // 10) and states.count("new") >= 2, (
        states
    )  # kills before and after the swap
    if command == "identify":  # never a temporary file inside the result folder (validate's is, until the next run)
        assert all(t["stray"] == [] for t in trials), [t for t in trials if t["stray"]]
    # a complete run afterwards removes what the kills left: temporary siblings, lock files
    assert final["final_exit"] == 0 and final["final_seed"] == 3000 and final["left"] == [], final

"""Pose studies: the "how many poses" curve, resuming from saved chunks, bad input, and Dask bit for bit."""

from __future__ import annotations

import importlib.util
import json
import signal
import time
from pathlib import Path

import numpy as np
import pytest

from robotcal import load_builtin
from robotcal.apps.cli import main
from robotcal.core import DataError
from robotcal.io import json_bytes
from robotcal.workflow import (
    StudyIncomplete,
    load_tolerances,
    local_runner,
    plan_study,
    pose_study,
    run_study,
    tolerance_vector,
)

HAS_DASK = importlib.util.find_spec("distributed") is not None
HAS_MUJOCO = importlib.util.find_spec("mujoco") is not None
SMALL = {"candidates": 300, "heldout": 30, "chunk": 20}


@pytest.fixture(scope="module")
def arm():
    return load_builtin("paper-arm")


@pytest.fixture(scope="module")
def tol(arm):
    return tolerance_vector(arm, {"d*": "0.5 mm"})


@pytest.mark.slow
def test_curve_falls_with_the_number_of_poses(arm, tol):
    """Held-out accuracy and length errors fall with K, each step within its stated 95 % interval, as 1/sqrt(K)."""
    s = pose_study(arm, tol, [8, 16, 32, 64], 200, 2e-5, candidates=600, heldout=50, chunk=100, seed=3)
    rows = s.rows()
    assert [r["poses"] for r in rows] == [8, 16, 32, 64] and all(not r["failed"] for r in rows)
    for key in ("heldout_rms_m", "length"):
        bands = [r["heldout_rms_m"] if key == "heldout_rms_m" else r["parameter_rms"]["length"] for r in rows]
        for a, b in zip(bands, bands[1:]):
            assert b["median"] <= a["median_ci"][1]  # never significantly worse with more poses
            assert b["median_ci"][0] <= a["median"]
        assert bands[-1]["median_ci"][1] < bands[0]["median_ci"][0]  # and significantly better over the range
        assert 2.0 < bands[0]["median"] / bands[-1]["median"] < 4.0  # sqrt(8) = 2.83 for a linear problem
    nominal = s.to_dict()["nominal_heldout_rms_m"]["median"]
    assert rows[0]["heldout_rms_m"]["p90"] < 0.1 * nominal  # calibrating helps: the 0.5 mm errors are found
    assert s.to_dict()["inputs"]["prior"]["rule"] == "fixed"
    assert s.to_dict()["inputs"]["prior"]["scales"]["d3"] == pytest.approx(5e-4)


def test_same_seed_same_bytes_and_seed_matters(arm, tol):
    a = pose_study(arm, tol, [8, 16], 30, 2e-5, seed=1, **SMALL)
    b = pose_study(arm, tol, [8, 16], 30, 2e-5, seed=1, **SMALL)
    c = pose_study(arm, tol, [8, 16], 30, 2e-5, seed=2, **SMALL)
    assert json_bytes(a.to_dict()) == json_bytes(b.to_dict())
    assert not np.array_equal(a.heldout, c.heldout)


@pytest.mark.slow
@pytest.mark.skipif(not HAS_MUJOCO, reason="mujoco (the [sim] extra) is not installed")
def test_simulated_measurements_agree_with_the_kinematic_ones(arm, tol):
    """MuJoCo's settled poses (the servos deflect the joints by mrad) measure the same robots: the same accuracy."""
    kw = {**SMALL, "chunk": 3}
    sim = pose_study(arm, tol, [8, 16], 6, 2e-5, simulate=True, **kw)
    kin = pose_study(arm, tol, [8, 16], 6, 2e-5, **kw)
    assert sim.to_dict()["inputs"]["measured"].startswith("MuJoCo") and not (sim.status != 0).any()
    np.testing.assert_allclose(sim.heldout, kin.heldout, rtol=0.1)  # the same robots and noise, other poses' q
    assert not np.array_equal(sim.heldout, kin.heldout)


@pytest.mark.slow
def test_resumes_from_saved_chunks(arm, tol, tmp_path):
    """An interrupted run keeps its finished chunks; the next computes only the others and gives the same bytes."""
    plan = plan_study(arm, tol, [8, 16], 60, 2e-5, **SMALL)
    whole = run_study(plan)

    def interrupted(fn, plan, indices):
        yield indices[0], fn(plan, indices[0])
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_study(plan, interrupted, tmp_path / "ck")
    assert sorted(p.name for p in (tmp_path / "ck").iterdir()) == ["chunk-00000.npz", "plan.json"]
    asked: list[int] = []

    def counting(fn, plan, indices):
        asked.extend(indices)
        yield from local_runner(fn, plan, indices)

    again = run_study(plan, counting, tmp_path / "ck")
    assert asked == [1, 2]
    assert json_bytes(again.to_dict()) == json_bytes(whole.to_dict())
    other = plan_study(arm, tol, [8, 16], 60, 3e-5, **SMALL)
    with pytest.raises(DataError, match="other inputs"):
        run_study(other, None, tmp_path / "ck")


def test_a_missing_chunk_is_never_dropped(arm, tol):
    plan = plan_study(arm, tol, [8], 40, 2e-5, **SMALL)

    def loses_one(fn, plan, indices):
        yield from local_runner(fn, plan, indices[1:])

    with pytest.raises(StudyIncomplete, match="chunks 0 were not computed"):
        run_study(plan, loses_one)


def test_library_refuses_bad_input(arm, tol, tmp_path):
    with pytest.raises(DataError, match="poses= must list positive pose counts"):
        plan_study(arm, tol, [0, 10], 10, 2e-5)
    with pytest.raises(DataError, match="2 poses give 6 equations, not more than the 7 fitted parameters"):
        plan_study(arm, tol, [2, 10], 10, 2e-5)
    with pytest.raises(DataError, match="'z9' names no parameter of model 'paper-arm'"):
        tolerance_vector(arm, {"d*": 1e-3, "z9": 1e-3})
    with pytest.raises(DataError, match="encoder gains"):
        tolerance_vector(arm, {"gain*": 1e-4})
    with pytest.raises(DataError, match="'alpha2' is given in 'mm'"):
        tolerance_vector(arm, {"alpha2": "1 mm"})
    f = tmp_path / "t.yaml"
    f.write_text("d*: 0.5 mm\nbogus: 1 mm\n")
    with pytest.raises(DataError, match=rf"{f}: 'bogus' names no parameter"):
        load_tolerances(f, arm)


def _run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def _study_args(tmp_path, *more):
    tol = tmp_path / "tol.yaml"
    if not tol.exists():
        tol.write_text("d*: 0.5 mm\n")
    return ["study", "--model", "paper-arm", "--tolerances", tol, "--trials", "20", "--noise-mm", "0.02",
            "--candidates", "300", "--heldout", "30", "--chunk", "10", "--out", tmp_path / "out", *more]  # fmt: skip


@pytest.mark.parametrize(
    "more,pattern",
    [
        (["--poses", "0,10"], "--poses must list positive numbers of poses"),
        (["--poses", "2,10"], "--poses 2 poses give 6 equations, not more than the 7 fitted parameters"),
        (["--poses", "10,x"], "--poses must be comma-separated whole numbers"),
        (["--poses", "10", "--trials", "0"], "--trials must be a positive number"),
        (["--poses", "10", "--noise-mm", "nan"], "--noise-mm must be a finite positive number"),
        (["--poses", "10", "--workers", "2", "--scheduler", "tcp://x:1"], "either --workers"),
    ],
)
def test_cli_bad_input_exits_2_and_writes_nothing(capsys, tmp_path, more, pattern):
    argv = _study_args(tmp_path)
    code, _, err = _run(capsys, *(argv + more))
    assert code == 2 and pattern in err and "Traceback" not in err
    assert not (tmp_path / "out").exists() and not (tmp_path / "out.partial").exists()


def test_cli_unknown_tolerance_name(capsys, tmp_path):
    (tmp_path / "tol.yaml").write_text("d*: 0.5 mm\nd99: 1 mm\n")
    code, _, err = _run(capsys, *_study_args(tmp_path, "--poses", "10"))
    assert code == 2 and "tol.yaml: 'd99' names no parameter of model 'paper-arm'" in err
    assert not (tmp_path / "out").exists()


def test_cli_unreachable_scheduler_fails_in_time(capsys, tmp_path):
    t = time.monotonic()
    code, _, err = _run(
        capsys, *_study_args(tmp_path, "--poses", "10", "--scheduler", "tcp://127.0.0.1:9", "--timeout", "2")
    )
    assert code == 2 and time.monotonic() - t < 60
    assert (
        ("--scheduler tcp://127.0.0.1:9: no Dask scheduler answered within 2 s" in err)
        if HAS_DASK
        else ("pip install 'robotcal[cluster]'" in err)
    )
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_cli_writes_the_study_whole(capsys, tmp_path):
    code, out, err = _run(capsys, *_study_args(tmp_path, "--poses", "10,20", "--json"))
    assert code == 0, err
    doc = json.loads(out)
    files = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert {"manifest.json", "study.csv", "study.json"} <= set(files)
    assert json.loads((tmp_path / "out" / "study.json").read_text()) == doc
    assert not (tmp_path / "out.partial").exists()
    assert [r["poses"] for r in doc["rows"]] == [10, 20] and doc["inputs"]["trials"] == 20
    csv = (tmp_path / "out" / "study.csv").read_text().splitlines()
    assert csv[0].startswith("poses,heldout_rms_median_mm") and len(csv) == 3
    assert float(csv[1].split(",")[1]) == pytest.approx(doc["rows"][0]["heldout_rms_m"]["median"] * 1e3, rel=1e-5)
    code, _, err = _run(capsys, *_study_args(tmp_path, "--poses", "10,20"))
    assert code == 2 and "holds a result already" in err


@pytest.mark.slow
def test_cli_resumes_an_interrupted_study(capsys, tmp_path, arm):
    """Chunks saved by an interrupted run (in OUT.partial) are used, not recomputed; untouched, the result is the
    uninterrupted run's, byte for byte."""
    code, _, err = _run(capsys, *_study_args(tmp_path, "--poses", "10,20"))
    assert code == 0, err
    whole = (tmp_path / "out" / "study.json").read_bytes()
    plan = plan_study(
        arm, load_tolerances(tmp_path / "tol.yaml", arm), [10, 20], 20, 2e-5, candidates=300, heldout=30, chunk=10
    )

    def interrupted(fn, plan, indices):
        yield indices[0], fn(plan, indices[0])
        raise KeyboardInterrupt

    for name, tamper in (("again", False), ("tampered", True)):
        with pytest.raises(KeyboardInterrupt):
            run_study(plan, interrupted, tmp_path / f"{name}.partial")
        if tamper:  # chunk 0 as saved, with every held-out error set to 0.5 m: the result must show it
            path = tmp_path / f"{name}.partial" / "chunk-00000.npz"
            with np.load(path) as z:
                arrays = {n: z[n] for n in z.files}
            arrays["heldout"][:] = 0.5
            np.savez(path, **arrays)
        argv = _study_args(tmp_path, "--poses", "10,20")
        argv[argv.index("--out") + 1] = tmp_path / name
        code, _, err = _run(capsys, *argv)
        assert code == 0, err
        assert not (tmp_path / f"{name}.partial").exists()
        got = (tmp_path / name / "study.json").read_bytes()
        if tamper:
            assert json.loads(got)["rows"][0]["heldout_rms_m"]["p90"] == 0.5
        else:
            assert got == whole


@pytest.mark.skipif(not HAS_DASK, reason="dask[distributed] (the [cluster] extra) is not installed")
def test_dask_local_cluster_equals_the_local_run_bit_for_bit(arm, tol, tmp_path):
    from robotcal.workflow import dask_runner

    plan = plan_study(arm, tol, [8, 16], 60, 2e-5, **SMALL)
    local = run_study(plan)
    with dask_runner(workers=2) as runner:
        remote = run_study(plan, runner, tmp_path / "ck")
    assert json_bytes(remote.to_dict()) == json_bytes(local.to_dict())
    for name in ("heldout", "nominal", "errors", "status", "iterations"):
        assert np.array_equal(getattr(remote, name), getattr(local, name))
    assert len(list(Path(tmp_path / "ck").glob("chunk-*.npz"))) == plan.n_chunks


def _dies(folder: str, always: int, once: int, plan, index):
    """A chunk function whose worker process dies: at chunk ``always`` every time, at chunk ``once`` the first time."""
    import os

    from robotcal.workflow import run_chunk

    mark = Path(folder) / f"died-{index}"
    if index == always or (index == once and not mark.exists()):
        mark.touch()
        os._exit(1)
    return run_chunk(plan, index)


def _too_long(*_):
    raise AssertionError("the study on a cluster with dying workers did not end within 240 s")


@pytest.mark.study
@pytest.mark.skipif(not HAS_DASK, reason="dask[distributed] (the [cluster] extra) is not installed")
def test_a_dying_worker_is_retried_or_its_chunk_reported(arm, tol, tmp_path):
    """Chunk 1's worker dies once, chunk 2's every time: every chunk comes back (equal to the local one) or is named
    in the error, chunk 2 among them; none is dropped. (Dask counts a death against every task the worker held.)"""
    import functools
    import re
    import sys

    import cloudpickle

    from robotcal.workflow import dask_runner, run_chunk

    cloudpickle.register_pickle_by_value(sys.modules[__name__])  # the workers cannot import this test module
    plan = plan_study(arm, tol, [8], 80, 2e-5, **SMALL)
    fn = functools.partial(_dies, str(tmp_path), 2, 1)
    got: dict[int, dict] = {}
    signal.signal(signal.SIGALRM, _too_long)
    signal.alarm(240)  # a hang fails the test (it hung once in some ten runs on a loaded machine: see the report)
    try:
        with dask_runner(workers=2) as runner, pytest.raises(StudyIncomplete) as e:
            for i, chunk in runner(fn, plan, list(range(plan.n_chunks))):
                got[i] = chunk
    finally:
        signal.alarm(0)
    named = {int(m) for m in re.findall(r"(?:chunks |\), )(\d+) \(", str(e.value))}
    assert 2 in named and 2 not in got  # chunk 1 dies once if it ran at all (Dask may fail it as a bystander)
    assert named | set(got) == set(range(plan.n_chunks)) and not named & set(got)
    assert "run the same command again" in str(e.value)
    for i, chunk in got.items():
        for name, a in run_chunk(plan, i).items():
            assert np.array_equal(chunk[name], a)


@pytest.mark.skipif(not HAS_DASK, reason="dask[distributed] (the [cluster] extra) is not installed")
def test_a_cluster_without_workers_fails_in_time_naming_every_chunk(arm, tol):
    """An existing scheduler (--scheduler) with no worker: after the timeout every chunk is named, no hang."""
    import distributed

    from robotcal.workflow import dask_runner

    plan = plan_study(arm, tol, [8], 40, 2e-5, **SMALL)
    with distributed.LocalCluster(n_workers=0, dashboard_address=None) as cluster:
        t = time.monotonic()
        pattern = r"chunks \d \(no worker on the cluster for \d+ s\), \d "
        with (
            pytest.raises(StudyIncomplete, match=pattern),
            dask_runner(scheduler=cluster.scheduler_address, timeout=6) as run,
        ):
            run_study(plan, run)
        assert time.monotonic() - t < 60


@pytest.mark.slow
def test_cli_calibrates_what_the_tolerances_draw_by_default(capsys, tmp_path):
    """A URDF robot has no d*: without --params the study calibrates the parameters its tolerances draw
    that poses can tell apart (z1 + z2 is one length), and the calibrated points are right to well within the
    tolerance."""
    (tmp_path / "tol.yaml").write_text("z1: 0.5 mm\nz2: 0.5 mm\nz3: 0.5 mm\nx4: 0.5 mm\n")  # z2 adds to z1
    urdf = Path(__file__).parent / "models" / "chains" / "rosi_tool0.urdf"
    argv = ["study", "--model", urdf, "--tolerances", tmp_path / "tol.yaml", "--trials", "3", "--noise-mm", "0.02",
            "--poses", "12", "--candidates", "200", "--heldout", "20", "--out", tmp_path / "out"]  # fmt: skip
    code, out, err = _run(capsys, *argv)
    assert code == 0, err
    doc = json.loads((tmp_path / "out" / "study.json").read_text())
    fitted = doc["inputs"]["parameters"]
    assert sorted(fitted) == ["x4", "z1", "z3"] and "drawn but held at nominal, as no pose determines them: z2" in err
    assert doc["rows"][0]["heldout_rms_m"]["median"] < 0.5e-3 / 10  # z1 takes z2's error: the points stay right

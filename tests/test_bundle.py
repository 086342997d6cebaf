"""The result bundle: written and read by the library, a folder written as a unit, honest figures."""

from __future__ import annotations

import errno
import hashlib
import json
import subprocess
import sys
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

from conftest import measure, perturbed
from robotcal import load_builtin
from robotcal.apps.cli import main
from robotcal.core import DataError, RobotcalWarning
from robotcal.design import candidate_poses
from robotcal.io import OutputError, verify_folder
from robotcal.report import render_report, write_report
from robotcal.validation import compare_errors
from robotcal.workflow import RESULT_FILES, calibrate, position_errors, read_bundle, write_bundle

MODEL = "ur5e"


def _run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def _one_line(err: str) -> str:
    lines = [l for l in err.splitlines() if l.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


@contextmanager
def held_lock(folder: Path):
    """The lock of ``folder`` held by another process for the block."""
    code = "import sys; from robotcal.io._files import folder_lock\nwith folder_lock(sys.argv[1]):\n print('held', flush=True); sys.stdin.read()"
    p = subprocess.Popen(
        [sys.executable, "-c", code, str(folder)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    try:
        assert p.stdout.readline() == "held\n"
        yield
    finally:
        p.communicate("", timeout=30)


def _siblings(folder: Path) -> list[str]:
    """Temporary siblings a write may have left (the lock file is expected)."""
    return sorted(p.name for p in folder.parent.glob(f".{folder.name}.*") if not p.name.endswith(".lock"))


@pytest.fixture(scope="module")
def data():
    model = load_builtin(MODEL)
    truth = perturbed(model, np.random.default_rng(3))
    return model, measure(truth, candidate_poses(model, 40, seed=4), 5e-5, 1)


@pytest.fixture(scope="module")
def npz(tmp_path_factory, data):
    from robotcal.io import write_native

    model, d = data
    p = tmp_path_factory.mktemp("npz") / "m.npz"
    write_native(p, d, model)
    return p


@pytest.mark.slow
def test_python_calibration_writes_a_bundle_and_a_report_without_the_cli(tmp_path, data):
    model, d = data
    c = calibrate(model, d, "all", holdout=0.25, seed=2, register_frames=False)
    doc = c.to_dict()
    json.dumps(doc, allow_nan=False)  # no NaN anywhere, even without registration
    e = position_errors(model, None, d.subset(list(c.poses.used)))
    assert doc["registration"]["registered"] is False
    assert doc["registration"]["rms_mm"] == pytest.approx(1e3 * np.sqrt(np.mean(np.sum(e**2, axis=1))), rel=1e-12)
    assert doc["quantities"] == ["position"] and doc["noise_sigmas"]["position"] == pytest.approx(5e-5, rel=0.3)

    summary = write_bundle(c, tmp_path / "res")
    b = read_bundle(tmp_path / "res")
    assert b.summary.to_dict() == summary and set(b.manifest["files"]) == set(RESULT_FILES)
    for name, entry in b.manifest["files"].items():
        assert hashlib.sha256((tmp_path / "res" / name).read_bytes()).hexdigest() == entry["sha256"]
    h = summary["holdout"]
    assert h["poses"] == 10 and h["verdict"] == "better"
    lo, hi = h["after_mm"]["rms_ci95"]
    assert lo <= h["after_mm"]["rms"] <= hi < 0.2 < 1.0 < h["before_mm"]["rms_ci95"][0]
    d_lo, d_hi = h["difference_mm"]["ci95"]
    assert d_lo <= h["difference_mm"]["rms"] <= d_hi < 0
    # the calibrated model that was written is the one that was fitted
    q = candidate_poses(model, 50, seed=9)
    from robotcal import forward_kinematics

    assert np.abs(forward_kinematics(b.calibrated, q) - forward_kinematics(c.calibrated, q)).max() < 1e-12

    html = render_report(b)
    assert "Data: given from Python" in html and "Fitted quantities: <b>position</b>" in html
    assert f"{h['after_mm']['rms']:.4g}" in html and f"[{lo:.4g}, {hi:.4g}]" in html
    assert "a significant improvement" in html
    path = write_report(tmp_path / "res")
    assert path.read_text() == html and "report.html" not in verify_folder(tmp_path / "res")["files"]


def test_a_folder_whose_files_do_not_match_is_refused(tmp_path, capsys, data, npz):
    model, d = data
    write_bundle(calibrate(model, d, "joint_offsets,base,tool", seed=0), tmp_path / "res")
    with (tmp_path / "res" / "calibrated.yaml").open("a") as f:
        f.write("# edited\n")
    with pytest.raises(DataError, match=r"calibrated\.yaml does not match its manifest entry"):
        read_bundle(tmp_path / "res")
    for argv in (["report", tmp_path / "res"], ["validate", "--result", tmp_path / "res", "--data", npz]):
        code, _, err = _run(capsys, *argv)
        assert code == 2 and "calibrated.yaml does not match its manifest entry" in _one_line(err)
    assert not (tmp_path / "res" / "report.html").exists() and not (tmp_path / "res" / "validation.json").exists()
    (tmp_path / "res" / "manifest.json").unlink()
    code, _, err = _run(capsys, "report", tmp_path / "res")
    assert code == 2 and "manifest.json is missing (a result.json is there)" in _one_line(err)


@pytest.mark.slow
def test_force_replaces_the_whole_folder(tmp_path, capsys, npz):
    res = tmp_path / "res"
    common = [
        "identify",
        "--model",
        MODEL,
        "--data",
        npz,
        "--params",
        "joint_offsets,base,tool",
        "--out",
        res,
        "--quiet",
    ]
    assert _run(capsys, *common, "--seed", 1)[0] == 0
    assert _run(capsys, "report", res, "--quiet")[0] == 0
    assert _run(capsys, "validate", "--result", res, "--data", npz, "--quiet")[0] == 0
    first = (res / "result.json").read_bytes()
    assert json.loads((res / "validation.json").read_text())["result_sha256"] == hashlib.sha256(first).hexdigest()
    code, _, err = _run(capsys, *common, "--seed", 2)
    assert code == 2 and "holds a result already; pass --force to replace it" in _one_line(err)
    assert (res / "result.json").read_bytes() == first and (res / "report.html").exists()
    assert _run(capsys, *common, "--seed", 2, "--force")[0] == 0
    assert sorted(p.name for p in res.iterdir()) == sorted(
        [*RESULT_FILES, "manifest.json"]
    )  # no old report or validation
    s = json.loads((res / "result.json").read_text())
    assert s["seed"] == 2 and verify_folder(res) and _siblings(res) == []
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "mine.txt").write_text("keep")
    code, _, err = _run(capsys, *common[:-3], "--out", tmp_path / "notes", "--force")
    assert code == 2 and "holds no robotcal result" in _one_line(err) and (tmp_path / "notes" / "mine.txt").exists()


@pytest.mark.slow
def test_output_problems_are_one_line_errors(tmp_path, capsys, npz, monkeypatch):
    import robotcal.io._files as files

    common = ["identify", "--model", MODEL, "--data", npz, "--params", "joint_offsets,base,tool"]
    (tmp_path / "afile").write_text("x")
    code, _, err = _run(capsys, *common, "--out", tmp_path / "afile")
    assert code == 2 and "afile: exists and is a file, not a folder" in _one_line(err)
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    code, _, err = _run(capsys, *common, "--out", ro)
    ro.chmod(0o755)
    assert code == 2 and "the output folder is read-only (mode 0555)" in _one_line(err)

    res = tmp_path / "res"
    assert _run(capsys, *common, "--out", res, "--quiet")[0] == 0
    old = {p.name: p.read_bytes() for p in res.iterdir()}
    calls = []
    real = files._write_file

    def full_disk(path, data):
        calls.append(path)
        if len(calls) == 3:
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        return real(path, data)

    monkeypatch.setattr(files, "_write_file", full_disk)
    code, _, err = _run(capsys, *common, "--out", res, "--force", "--seed", 5)
    assert code == 2 and "no space left on the device" in _one_line(err) and len(calls) == 3
    assert {p.name: p.read_bytes() for p in res.iterdir()} == old and _siblings(res) == []
    monkeypatch.setattr(files, "_write_file", real)

    def no_space(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(files.os, "fsync", no_space)
    # --quiet: a loaded machine (parallel tests) takes over 2 s, and a progress line would join the error
    code, _, err = _run(capsys, "simulate", "--model", MODEL, "--random", 12, "--out", tmp_path / "m.npz", "--quiet")
    monkeypatch.undo()
    assert code == 2 and "m.npz: cannot write (no space left on the device)" in _one_line(err)
    assert list(tmp_path.glob("*m.npz*")) == []

    with held_lock(res):  # another run is writing
        code, _, err = _run(capsys, *common, "--out", res, "--force", "--seed", 5)
    assert code == 2 and "another robotcal run is writing this folder (lock " in _one_line(err)
    assert {p.name: p.read_bytes() for p in res.iterdir()} == old


def test_ctrl_c_exits_130_and_leaves_no_partial_output(tmp_path, capsys, npz, monkeypatch):
    import robotcal.io._files as files
    import robotcal.workflow._points

    common = [
        "identify",
        "--model",
        MODEL,
        "--data",
        npz,
        "--params",
        "joint_offsets,base,tool",
        "--out",
        tmp_path / "res",
    ]
    real = files._write_file
    calls = []

    def interrupted(path, data):
        calls.append(path)
        if len(calls) == 4:
            raise KeyboardInterrupt
        return real(path, data)

    monkeypatch.setattr(files, "_write_file", interrupted)
    code, _, err = _run(capsys, *common)
    assert code == 130 and _one_line(err) == "robotcal: interrupted" and len(calls) == 4
    assert not (tmp_path / "res").exists() and _siblings(tmp_path / "res") == []
    monkeypatch.setattr(files, "_write_file", real)

    def stop(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(robotcal.workflow._points, "identify", stop)  # the points flow's fits
    code, out, err = _run(capsys, *common)
    # interrupted while computing: nothing was started on disk, not even a lock or a temporary folder
    assert code == 130 and _one_line(err) == "robotcal: interrupted"
    assert not (tmp_path / "res").exists() and _siblings(tmp_path / "res") == []


@pytest.mark.slow
def test_holdout_zero_shows_fit_residuals_labelled_as_such(tmp_path, capsys, npz):
    code, out, _ = _run(
        capsys,
        "identify",
        "--model",
        MODEL,
        "--data",
        npz,
        "--params",
        "joint_offsets,base,tool",
        "--holdout",
        0,
        "--out",
        tmp_path / "res",
    )
    assert code == 0
    text = " ".join(out.split())
    assert "held-out poses" not in text.replace("no poses held out", "")
    assert "Fit residuals of the 40 fitted poses (no poses held out: not an accuracy figure)" in text
    s = json.loads((tmp_path / "res" / "result.json").read_text())
    assert s["holdout"] == {"method": "none", "count": 0, "poses": 0}
    res = np.array(s["residuals_m"])
    assert s["fit_residuals"]["after_mm"]["rms"] == pytest.approx(
        1e3 * np.sqrt(np.mean(np.sum(res**2, axis=1))), rel=1e-12
    )
    assert f"{s['fit_residuals']['after_mm']['rms']:.4g}" in text
    write_report(tmp_path / "res")
    html = (tmp_path / "res" / "report.html").read_text()
    assert "<h2>Fit residuals (no poses held out, 40 fitted poses)</h2>" in html and "Accuracy on held-out" not in html


@pytest.mark.slow
def test_intervals_cover_the_true_rms():
    """Gaussian errors of known sigma: the RMS intervals cover sqrt(3) sigma about 95 % of the time."""
    rng = np.random.default_rng(0)
    sigma, n, trials = 1e-4, 30, 200
    hit_b = hit_d = 0
    for t in range(trials):
        b, a = rng.normal(0, sigma, (n, 3)), rng.normal(0, sigma, (n, 3))
        c = compare_errors(b, a, seed=t)
        lo, hi = c["before_mm"]["rms_ci95"]
        hit_b += lo <= np.sqrt(3) * sigma * 1e3 <= hi
        d_lo, d_hi = c["difference_mm"]["ci95"]
        hit_d += d_lo <= 0 <= d_hi  # the two models are equally good
    assert 0.88 <= hit_b / trials <= 0.99 and 0.88 <= hit_d / trials <= 0.995
    # many poses: the normal approximation, half-width 1.96 sigma / sqrt(2 n) for Gaussian errors
    n = 5000
    c = compare_errors(rng.normal(0, sigma, (n, 3)), rng.normal(0, 2 * sigma, (n, 3)))
    lo, hi = c["before_mm"]["rms_ci95"]
    assert (hi - lo) / 2 == pytest.approx(1.96 * sigma * 1e3 / np.sqrt(2 * n), rel=0.08)
    assert c["verdict"] == "worse" and "normal approximation" in c["difference_mm"]["method"]
    assert compare_errors(np.ones((4, 3)), np.zeros((4, 3)))["verdict"] == "too few poses"
    # two models that agree to rounding are not told apart, however tight the interval
    tiny = compare_errors(rng.normal(0, 1e-16, (30, 3)), rng.normal(0, 3e-16, (30, 3)))
    assert tiny["difference_mm"]["ci95"][0] > 0 and tiny["verdict"] == "not significant"


def test_an_improvement_that_is_not_significant_is_said_so(data):
    """Only the frames are off: calibrating the joint offsets cannot beat the frames-only model."""
    model, _ = data
    q = candidate_poses(model, 60, seed=5)
    from dataclasses import replace

    from robotcal.core import xyz_rpy_to_matrix

    truth = replace(model, base=xyz_rpy_to_matrix([0.01, -0.02, 0.005], [0.001, 0.002, -0.001]) @ model.base)
    c = calibrate(model, measure(truth, q, 1e-4, 3), "joint_offsets,base,tool", holdout=0.3, seed=0)
    h = c.holdout.comparison
    assert h.verdict == "not significant"
    lo, hi = h.difference.ci95
    assert lo < 0 < hi and abs(h.difference.rms) < 0.05
    assert any(w.startswith("the improvement over the frames-only model is not significant") for w in c.warnings)


@pytest.mark.slow
def test_validate_warns_when_the_calibration_is_worse(tmp_path, capsys):
    from robotcal.io import write_native

    model = load_builtin(MODEL)
    robot_a = perturbed(model, np.random.default_rng(1), 2e-3, names=["a2", "a3", "d4", "d5", "d6"])  # calibrated ...
    for name, truth, seed in (("a", robot_a, 1), ("other", model, 2)):  # ... and validated on another robot
        write_native(tmp_path / f"{name}.npz", measure(truth, candidate_poses(model, 30, seed=seed), 2e-5, seed), model)
    assert (
        _run(
            capsys,
            "identify",
            "--model",
            MODEL,
            "--data",
            tmp_path / "a.npz",
            "--params",
            "a2,a3,d4,d5,d6,base,tool",
            "--out",
            tmp_path / "res",
            "--quiet",
        )[0]
        == 0
    )
    code, out, _ = _run(capsys, "validate", "--result", tmp_path / "res", "--data", tmp_path / "other.npz")
    v = json.loads((tmp_path / "res" / "validation.json").read_text())
    assert code == 1 and v["verdict"] == "worse" and v["worse_than_before"] is True
    assert v["after_mm"]["rms"] > v["before_mm"]["rms"] and v["difference_mm"]["ci95"][0] > 0
    assert "warning: the calibrated model is significantly worse than the frames-only model" in " ".join(out.split())
    assert v["warnings"][0].startswith("the calibrated model is significantly worse")
    html = write_report(tmp_path / "res").read_text()
    assert "Validation on other data (30 poses)" in html and "significantly worse" in html


def test_folder_swap_without_renameat2_and_recovery_after_a_kill(tmp_path, monkeypatch):
    import robotcal.io._files as files

    target = tmp_path / "res"
    files.write_folder(target, {"result.json": b"{}\n", "a.txt": b"one"})
    monkeypatch.setattr(files, "_exchange", lambda a, b: False)  # a platform without an atomic exchange
    files.write_folder(target, {"result.json": b"{}\n", "a.txt": b"two"}, force=True)
    assert (target / "a.txt").read_bytes() == b"two" and verify_folder(target)["files"]["a.txt"]["bytes"] == 3
    assert _siblings(target) == []
    # killed between the two renames: the old folder is aside, the new one never arrived
    target.rename(tmp_path / ".res.old-x")
    (tmp_path / ".res.tmp-y").mkdir()
    with (
        pytest.raises(OutputError, match="holds a result already"),
        pytest.warns(RobotcalWarning) as notes,
    ):
        files.write_folder(target, {"result.json": b"{}\n", "a.txt": b"three"})  # the old result came back first
    said = [str(w.message) for w in notes]
    assert any(m.startswith("restored ") and "from .res.old-x" in m for m in said), said
    assert any(m.startswith("removed ") and ".res.tmp-y, a temporary folder" in m for m in said), said
    assert (target / "a.txt").read_bytes() == b"two" and _siblings(target) == []
    with pytest.raises(ValueError, match="not a plain result file name"):
        files.write_folder(tmp_path / "x", {"../evil": b""})


@pytest.mark.pipeline  # a whole command-line pipeline: not in make test-fast
def test_a_python_user_gets_the_cli_report_for_the_same_data(tmp_path, capsys):
    """calibrate + write_bundle + write_report from Python give the CLI's bundle and report, byte for byte."""
    from robotcal import Measurements
    from robotcal.io import load_robot, read_measurements, write_native

    model = load_builtin(MODEL)
    truth = perturbed(model, np.random.default_rng(5))
    q = candidate_poses(model, 16, seed=6)
    q[5, 0] = model.joint_limits[0, 1] + 5e-4  # past the limit within the tolerance: a reader's warning
    m = measure(truth, q, 5e-5, 2)
    npz = write_native(tmp_path / "m.npz", Measurements(m.q, m.position, time=0.1 * np.arange(len(q))), model)
    params = "joint_offsets,base,tool"
    code, _, err = _run(
        capsys, "identify", "--model", MODEL, "--data", npz, "--params", params, "--out", tmp_path / "cli", "--quiet"
    )
    assert code == 0, err
    assert _run(capsys, "report", tmp_path / "cli", "--quiet")[0] == 0

    robot = load_robot(MODEL)
    data, read = read_measurements(npz, robot)
    c = calibrate(robot, data, params)
    sources = {"read": read.to_dict(), "model_source": MODEL, "model_description": robot.description}
    write_bundle(c, tmp_path / "py", data, sources={**sources, "model_warnings": [], "data": str(npz)})
    page = write_report(tmp_path / "py").read_text()
    cli_page = (tmp_path / "cli" / "report.html").read_text()
    assert (tmp_path / "py" / "result.json").read_bytes() == (tmp_path / "cli" / "result.json").read_bytes()
    assert page == cli_page
    assert "joint value beyond the joint limits" in page and "<h2>Trajectory" in page and "m.npz" in page
    # without provenance only the header says less: every section after the warnings is the CLI's
    write_bundle(c, tmp_path / "bare", data)
    bare = render_report(read_bundle(tmp_path / "bare"))
    assert "Data: given from Python" in bare and "joint value beyond" not in bare
    assert bare.split("<h2>Accuracy on held-out poses")[1] == cli_page.split("<h2>Accuracy on held-out poses")[1]
    # .model is a robot and .parameters values everywhere: the pre-release names are gone
    assert c.model.name == c.result.model_name == MODEL and c.parameters_asked == params
    assert not hasattr(c, "parameters") and not hasattr(c.result, "model")


@pytest.mark.slow
def test_validate_names_outliers_and_gives_the_figures_without_them(tmp_path, capsys):
    """Two validation rows 4 mm off: named in a warning, the figures and the verdict on all rows as before, and
    beside them the same figures without the two (validation.json ``outliers``, the console, the report)."""
    from robotcal.io import load_model, write_native
    from robotcal.kinematics import forward_kinematics

    model = load_builtin(MODEL)
    robot = perturbed(model, np.random.default_rng(1), 2e-3, names=["a2", "a3", "d4", "d5", "d6"])
    write_native(tmp_path / "a.npz", measure(robot, candidate_poses(model, 30, seed=1), 2e-5, 1), model)
    from dataclasses import replace

    held = measure(robot, candidate_poses(model, 20, seed=2), 2e-5, 2)
    bad, pos = [3, 11], np.array(held.position)
    pos[bad] += 4e-3
    held = replace(held, position=pos)
    write_native(tmp_path / "held.npz", held, model)
    fit = ["identify", "--model", MODEL, "--data", tmp_path / "a.npz", "--params", "a2,a3,d4,d5,d6,base,tool"]
    assert _run(capsys, *fit, "--out", tmp_path / "res", "--quiet")[0] == 0
    code, out, _ = _run(capsys, "validate", "--result", tmp_path / "res", "--data", tmp_path / "held.npz")
    v = json.loads((tmp_path / "res" / "validation.json").read_text())
    o = v["outliers"]
    assert code == 0 and o["rows"] == bad and v["count"] == 20 and o["without"]["count"] == 18
    e = forward_kinematics(load_model(tmp_path / "res" / "calibrated.yaml"), held.q)[:, :3, 3] - held.position
    keep = np.setdiff1d(np.arange(20), bad)
    assert abs(o["without"]["after_mm"]["rms"] - np.sqrt(np.mean(np.sum(e[keep] ** 2, 1))) * 1e3) < 1e-9
    assert abs(v["after_mm"]["rms"] - np.sqrt(np.mean(np.sum(e**2, 1))) * 1e3) < 1e-9  # all rows, as before
    assert v["after_mm"]["rms"] > 5 * o["without"]["after_mm"]["rms"] and o["without"]["verdict"] == "better"
    assert v["verdict"] == "not significant"  # the verdict on every row is kept: two rows swamp it
    said = " ".join(out.split())
    assert "Without the 2 outlier row(s) [3, 11]" in said and "2 validation poses look like outliers" in said
    page = write_report(tmp_path / "res").read_text()
    assert "Outliers: rows [3, 11] of the data" in page

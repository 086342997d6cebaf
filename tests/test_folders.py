"""Result folders you can trust: the cases of tests/limits_cases_folders.py, fault injection, two runs at once."""

from __future__ import annotations

import errno
import json
import os
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

import robotcal.io._files as files
import robotcal.report._html  # noqa: F401  (imported once here: the timed runs do not pay for it)
import robotcal.workflow._calibrate as calibrate_module
import robotcal.workflow._validate  # noqa: F401
from conftest import measure, perturbed
from limits_cases_folders import CASES, DATA, identify
from robotcal import load_builtin
from robotcal.apps.cli import main
from robotcal.core import RobotcalError
from robotcal.design import candidate_poses
from robotcal.io import OutputError, write_folder, write_native
from robotcal.report import write_report
from robotcal.workflow import read_bundle

FAST = 5.0
"""Seconds within which a refusal before work, or of a tampered folder, must come: a FIFO read would
block for ever, and a refusal takes well under a second on a quiet machine (up to 2 s seen at a load of 7,
where the first call imports the report's modules)."""


@dataclass
class Ctx:
    tmp: Path
    result: Path
    data: Path
    file: str = ""


@pytest.fixture(scope="module")
def prepared(tmp_path_factory):
    """A measurement file and a complete result folder made from it (seed 1), copied for every case."""
    d = tmp_path_factory.mktemp("prepared")
    model = load_builtin("ur5e")
    data = measure(perturbed(model, np.random.default_rng(1)), candidate_poses(model, 20, seed=2), 5e-5, 3)
    write_native(d / "m.npz", data, model)
    ctx = Ctx(d, d / "res", d / "m.npz")
    assert main(identify(ctx, d / "res", "--seed", "1")) == 0
    return ctx


def _ctx(tmp_path: Path, prepared: Ctx) -> Ctx:
    shutil.copytree(prepared.result, tmp_path / "res")
    shutil.copy(prepared.data, tmp_path / "m.npz")
    return Ctx(tmp_path, tmp_path / "res", tmp_path / "m.npz")


def _line(err: str) -> str:
    lines = [l for l in err.splitlines() if l.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def _strays(tmp: Path) -> list[str]:
    """Temporary siblings and lock files left anywhere below ``tmp``."""
    return sorted(
        str(p.relative_to(tmp))
        for p in tmp.rglob(".*")
        if p.name.endswith(".lock") or ".tmp-" in p.name or ".old-" in p.name or p.name.endswith(".tmp")
    )


def _no_work(monkeypatch) -> None:
    """Any expensive step (a fit, a validation, a simulation) fails the test: refusals come before work."""

    def work(*a, **k):
        raise AssertionError("the command started its work before refusing")

    monkeypatch.setattr(calibrate_module, "calibrate", work)
    monkeypatch.setattr(robotcal.workflow._validate, "validate", work)
    import robotcal.simulation._mujoco as mj

    monkeypatch.setattr(mj, "Simulator", work)


class held_lock:
    """The lock of a folder held by another process (``with held_lock(folder): ...``)."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder

    def __enter__(self):
        code = (
            "import sys\nfrom robotcal.io._files import folder_lock\n"
            "with folder_lock(sys.argv[1]):\n print('held', flush=True); sys.stdin.read()"
        )
        self.p = subprocess.Popen(
            [sys.executable, "-c", code, str(self.folder)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
        )
        assert self.p.stdout.readline() == "held\n"
        return self

    def __exit__(self, *exc):
        self.p.communicate("", timeout=30)


def _interrupt_at(monkeypatch, k: int, exc: BaseException) -> list:
    """Raise ``exc`` at the k-th file write (1-based); returns the list of calls."""
    calls: list = []
    real = files._write_file

    def write(path, data):
        calls.append(path)
        if len(calls) == k:
            raise exc
        return real(path, data)

    monkeypatch.setattr(files, "_write_file", write)
    return calls


SETUP_CASES = [c for c in CASES if "setup" in c]
TAMPERS = [(c, name) for c in CASES if "tamper" in c for name in c["files"]]


def test_cases_are_well_formed():
    ids = [c["id"] for c in CASES]
    assert len(ids) == len(set(ids))
    for c in CASES:
        assert {"id", "input", "outcome", "exit", "message"} <= set(c)
        assert c["outcome"] in ("refused", "warned", "untrusted", "interrupted")
        assert c["exit"] == {"refused": 2, "untrusted": 2, "warned": 0, "interrupted": 130}[c["outcome"]]
        assert ("setup" in c) != ("tamper" in c)


@pytest.mark.slow
@pytest.mark.parametrize("case", SETUP_CASES, ids=[c["id"] for c in SETUP_CASES])
def test_case_from_the_command_line(case, tmp_path, prepared, capsys, monkeypatch):
    ctx = _ctx(tmp_path, prepared)
    argv = case["setup"](ctx)
    before = {p.name: p.read_bytes() for p in ctx.result.iterdir() if p.is_file()}
    if case["exit"] == 2:
        _no_work(monkeypatch)
    if "interrupt" in case:
        _interrupt_at(monkeypatch, case["interrupt"], KeyboardInterrupt())
    capsys.readouterr()
    with held_lock(ctx.result) if case.get("lock") else _nothing():
        t0 = time.perf_counter()
        code = main(argv)
        elapsed = time.perf_counter() - t0
    (tmp_path / "ro").exists() and (tmp_path / "ro").chmod(0o755)
    _, err = capsys.readouterr()
    assert code == case["exit"], err
    if case["exit"] != 0:
        assert case["message"] in _line(err)
        assert {p.name: p.read_bytes() for p in ctx.result.iterdir() if p.is_file()} == before  # the old result
    else:
        assert case["message"] in err and "Traceback" not in err
        read_bundle(ctx.result)  # a complete result
    if case["exit"] == 2:
        assert elapsed < FAST, elapsed
    if "check" in case:
        assert case["check"](ctx)
    assert _strays(tmp_path) == []  # no lock file, no temporary sibling, whatever happened


class _nothing:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


@pytest.mark.parametrize(
    "case",
    [c for c in SETUP_CASES if c["exit"] == 2 and c["id"].startswith(("force", "result-without", "not-empty", "out-"))],
    ids=lambda c: c["id"],
)
def test_case_from_python(case, tmp_path, prepared):
    """The same folder refusals from write_folder (what write_bundle calls), with the Python spelling."""
    ctx = _ctx(tmp_path, prepared)
    argv = case["setup"](ctx)
    out = argv[argv.index("--out") + 1]
    contents = {n: (prepared.result / n).read_bytes() for n in DATA}
    with held_lock(ctx.result) if case.get("lock") else _nothing(), pytest.raises(OutputError) as e:
        write_folder(out, contents, force="--force" in argv)
    (tmp_path / "ro").exists() and (tmp_path / "ro").chmod(0o755)
    msg = str(e.value)
    assert case.get("python", case["message"]) in msg and "--force" not in msg
    if "check" in case:
        assert case["check"](ctx)
    assert _strays(tmp_path) == []


@pytest.mark.parametrize("case,name", TAMPERS, ids=[f"{c['id']}-{n}" for c, n in TAMPERS])
def test_a_tampered_result_folder_is_refused(case, name, tmp_path, prepared, capsys):
    ctx = _ctx(tmp_path, prepared)
    case["tamper"](ctx.result, name)
    listing = sorted(os.listdir(ctx.result))
    for argv in (["report", str(ctx.result)], ["validate", "--result", str(ctx.result), "--data", str(ctx.data)]):
        t0 = time.perf_counter()
        code = main(argv)
        elapsed = time.perf_counter() - t0
        line = _line(capsys.readouterr()[1])
        assert code == 2 and case["message"] in line and elapsed < FAST, (line, elapsed)
        assert name in line  # names the file
    with pytest.raises(RobotcalError) as e:
        read_bundle(ctx.result)
    assert case["message"] in str(e.value)
    with pytest.raises(RobotcalError):
        write_report(ctx.result)
    assert sorted(os.listdir(ctx.result)) == listing and _strays(tmp_path) == []  # nothing written, nothing left


@pytest.mark.slow
def test_a_users_file_survives_every_command(tmp_path, prepared, capsys):
    """A file of the user's inside a result folder: every command, with and without --force, keeps it."""
    ctx = _ctx(tmp_path, prepared)
    (ctx.result / "notes.txt").write_text("precious")
    runs = [
        identify(ctx, ctx.result),
        identify(ctx, ctx.result, "--force"),
        ["validate", "--result", str(ctx.result), "--data", str(ctx.data), "--quiet"],
        ["report", str(ctx.result), "--quiet"],
        ["simulate", "--model", "ur5e", "--random", "3", "--out", str(ctx.result), "--quiet"],
    ]
    codes = [main(a) for a in runs]
    capsys.readouterr()
    assert codes == [2, 2, 0, 0, 2]
    assert (ctx.result / "notes.txt").read_text() == "precious"
    assert read_bundle(ctx.result).summary.seed == 1  # the old result, validated and reported
    # robotcal's own files beside it: a real report and validation are robotcal's, notes.txt is not
    (ctx.result / "notes.txt").unlink()
    assert main(identify(ctx, ctx.result, "--force", "--seed", "4")) == 0
    assert read_bundle(ctx.result).summary.seed == 4 and not (ctx.result / "report.html").exists()
    assert _strays(tmp_path) == []


def test_a_symlinked_out_replaces_the_folder_it_names(tmp_path, prepared, capsys):
    ctx = _ctx(tmp_path, prepared)
    (tmp_path / "link").symlink_to(ctx.result)
    assert main(identify(ctx, tmp_path / "link", "--force", "--seed", "6")) == 0
    assert (tmp_path / "link").is_symlink() and read_bundle(ctx.result).summary.seed == 6
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []  # no stale .tmp-* link
    assert _strays(tmp_path) == []


# ----------------------------------------------------------------------------- fault injection

FAULTS = ("_write_file", "_fsync_dir", "_exchange", "publish")
"""Every write step of the library's writers (robotcal.io._files): each one is made to fail in turn."""


def _states(cmd: str, ctx: Ctx, other: Path) -> tuple[list[str], object]:
    """The command line of ``cmd`` writing its new output, and a function that names what is on disk."""
    if cmd == "identify":

        def state():
            return {1: "old", 2: "new"}.get(read_bundle(ctx.result).summary.seed, "unexpected")

        return identify(ctx, ctx.result, "--force", "--seed", "2"), state
    if cmd == "validate":
        v = ctx.result / "validation.json"

        def state():
            return {"m.npz": "old", "other.npz": "new"}.get(Path(json.loads(v.read_text())["data"]).name, "unexpected")

        return ["validate", "--result", str(ctx.result), "--data", str(other), "--quiet"], state
    if cmd == "report":
        page = ctx.result / "report.html"

        def state():
            text = page.read_text()
            assert text.endswith("</html>\n")
            return "new" if "Validation on other data" in text else "old"

        return ["report", str(ctx.result), "--quiet"], state
    out = ctx.tmp / "sim.npz"

    def state():
        from robotcal.io import read_native

        return {11: "old", 12: "new"}.get(read_native(out)[0].meta["seed"], "unexpected")

    return ["simulate", "--model", "ur5e", "--random", "4", "--seed", "12", "--out", str(out), "--quiet"], state


def _old(cmd: str, ctx: Ctx, capsys) -> None:
    """The complete old output of ``cmd`` (``report``: a report written before the validation)."""
    if cmd == "validate":
        assert main(["validate", "--result", str(ctx.result), "--data", str(ctx.data), "--quiet"]) == 0
    if cmd == "report":
        assert main(["report", str(ctx.result), "--quiet"]) == 0
        assert main(["validate", "--result", str(ctx.result), "--data", str(ctx.data), "--quiet"]) == 0
    if cmd == "simulate":
        assert (
            main(
                [
                    "simulate",
                    "--model",
                    "ur5e",
                    "--random",
                    "4",
                    "--seed",
                    "11",
                    "--out",
                    str(ctx.tmp / "sim.npz"),
                    "--quiet",
                ]
            )
            == 0
        )
    capsys.readouterr()


@pytest.fixture
def cached(monkeypatch):
    """The fits and simulated poses of a command line remembered: each injected fault re-runs only the writing."""
    import robotcal.simulation as simulation

    memo: dict = {}
    fit, simulated = calibrate_module.calibrate, simulation.study

    def calibrate(*a, **k):
        key = ("fit", repr(a[2:]), repr(sorted(k.items())), a[1].q.tobytes())
        return memo[key] if key in memo else memo.setdefault(key, fit(*a, **k))

    def study(model, **k):
        key = ("study", model.name, repr(sorted(k.items())))
        return memo[key] if key in memo else memo.setdefault(key, simulated(model, **k))

    monkeypatch.setattr(calibrate_module, "calibrate", calibrate)
    monkeypatch.setattr(simulation, "study", study)


def _fresh(cmd: str, work: Path, prepared: Ctx, capsys):
    work.mkdir()
    ctx = _ctx(work, prepared)
    shutil.copy(ctx.data, work / "other.npz")
    _old(cmd, ctx, capsys)
    argv, state = _states(cmd, ctx, work / "other.npz")
    return ctx, argv, state


@pytest.mark.slow
@pytest.mark.parametrize(
    "cmd", ["identify", "validate", *(pytest.param(c, marks=pytest.mark.study) for c in ("report", "simulate"))]
)  # report and simulate are the slow ones (figures, MuJoCo): make test-studies
def test_a_fault_at_every_write_step_leaves_the_old_or_the_new_output(cmd, tmp_path, prepared, capsys, cached):
    """An exception (an I/O error, Ctrl-C) at each write step in turn: the old complete output or the new one."""
    ctx, argv, state = _fresh(cmd, tmp_path / "count", prepared, capsys)
    steps: list[str] = []
    with pytest.MonkeyPatch.context() as mp:
        for name in FAULTS:
            real = getattr(files, name)
            mp.setattr(files, name, lambda *a, _r=real, _n=name, **k: (steps.append(_n), _r(*a, **k))[1])
        assert main(argv) == 0 and state() == "new"
    capsys.readouterr()
    assert len(steps) >= 2, steps
    seen: dict[str, set[str]] = {"old": set(), "new": set()}
    faults = [
        (k, e) for k in range(len(steps)) for e in (OSError(errno.EIO, "Input/output error"), KeyboardInterrupt())
    ]
    for j, (k, exc) in enumerate(faults):
        ctx, argv, state = _fresh(cmd, tmp_path / f"t{j}", prepared, capsys)
        n = [0]

        def inject(real, *a, _k=k, _exc=exc, n=n, **kw):
            n[0] += 1
            if n[0] == _k + 1:
                raise _exc
            return real(*a, **kw)

        with pytest.MonkeyPatch.context() as mp:
            for name in FAULTS:
                mp.setattr(files, name, lambda *a, _r=getattr(files, name), **kw: inject(_r, *a, **kw))
            code = main(argv)
        _, err = capsys.readouterr()
        where = f"{type(exc).__name__} at step {k + 1} ({steps[k]})"
        s = state()
        assert "Traceback" not in err and s in ("old", "new"), (where, err)
        if code == 0:
            assert s == "new", where
        else:
            assert code == (2 if isinstance(exc, OSError) else 130), (where, err)
            assert code == 130 or s == "old", (where, err)  # "nothing was changed" is true
        if cmd != "simulate":
            read_bundle(ctx.result)  # the folder validates
        assert _strays(tmp_path / f"t{j}") == [], (where, _strays(tmp_path / f"t{j}"))
        seen[s].add(steps[k])
    assert seen["old"], seen  # a fault before the last step keeps the old output


_CLI = "import sys\nfrom robotcal.apps.cli import main\nsys.exit(main(sys.argv[1:]))"
_HELD_FIT = (
    "import os, sys, time\nimport robotcal.workflow._calibrate as c\nreal = c.calibrate\n"
    "def held(*a, **k):\n"
    "    end = time.time() + 120\n"
    "    while not os.path.exists(sys.argv[1]) and time.time() < end:\n"
    "        time.sleep(0.02)\n"
    "    return real(*a, **k)\n"
    "c.calibrate = held\nfrom robotcal.apps.cli import main\nsys.exit(main(sys.argv[2:]))"
)


@pytest.mark.slow
def test_two_identify_runs_into_one_folder_at_once(tmp_path, prepared):
    """One wins; the other is refused at once (while the first is still fitting), naming the lock."""
    ctx = Ctx(tmp_path, tmp_path / "res", prepared.data)
    go = tmp_path / "go"
    first = subprocess.Popen(
        [sys.executable, "-c", _HELD_FIT, str(go), *identify(ctx, ctx.result, "--seed", "5")],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        end = time.time() + 120
        while not (tmp_path / ".res.lock").exists() and time.time() < end and first.poll() is None:
            time.sleep(0.02)
        assert (tmp_path / ".res.lock").exists(), first.communicate()
        second = subprocess.run(
            [sys.executable, "-c", _CLI, *identify(ctx, ctx.result, "--seed", "6")],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert first.poll() is None  # the first one is still in its fit: the second did not wait for it
        assert second.returncode == 2
        line = _line(second.stderr)
        assert "another robotcal run is writing this folder" in line and str(tmp_path / ".res.lock") in line
    finally:
        go.touch()
        out, err = first.communicate(timeout=300)
    assert first.returncode == 0, err
    assert read_bundle(ctx.result).summary.seed == 5 and _strays(tmp_path) == []  # the lock file went too


def test_write_bundle_checks_the_folder_before_its_work(tmp_path, prepared, monkeypatch):
    """From Python: write_bundle refuses a folder with a user's file, with force=True, before the accuracy map."""
    import robotcal.identification._uncertainty as unc
    from robotcal.io import read_measurements
    from robotcal.workflow import write_bundle

    model = load_builtin("ur5e")
    c = calibrate_module.calibrate(model, read_measurements(prepared.data, model)[0], "joint_offsets,base,tool")
    ctx = _ctx(tmp_path, prepared)
    (ctx.result / "notes.txt").write_text("precious")

    def work(*a, **k):
        raise AssertionError("the accuracy map was computed before the folder was checked")

    monkeypatch.setattr(unc, "accuracy_map", work)
    for force, message in ((True, "not even with force=True"), (False, "not even with force=True")):
        with pytest.raises(OutputError, match=message):
            write_bundle(c, ctx.result, force=force)
    (ctx.result / "notes.txt").unlink()
    with pytest.raises(OutputError, match="holds a result already; pass force=True to replace it"):
        write_bundle(c, ctx.result)
    (tmp_path / "afile").write_text("x")
    with pytest.raises(OutputError, match="cannot be made: .*afile is a file, not a folder"):
        write_bundle(c, tmp_path / "afile" / "res")
    monkeypatch.undo()
    summary = write_bundle(c, ctx.result, force=True)
    assert read_bundle(ctx.result).summary.to_dict() == summary and _strays(tmp_path) == []


@pytest.mark.slow
def test_the_console_script_refuses_a_fifo_manifest_at_once(tmp_path, prepared):
    """From a real process: a manifest that is a FIFO, or a link to /dev/zero, is one line and exit 2, no hang."""
    ctx = _ctx(tmp_path, prepared)
    (ctx.result / "manifest.json").unlink()
    os.mkfifo(ctx.result / "manifest.json")
    run = subprocess.run(
        [sys.executable, "-c", _CLI, "report", str(ctx.result)], capture_output=True, text=True, timeout=120
    )
    assert run.returncode == 2 and "manifest.json: a FIFO (named pipe), not a regular file" in _line(run.stderr)
    (ctx.result / "manifest.json").unlink()
    (ctx.result / "manifest.json").symlink_to("/dev/zero")
    run = subprocess.run(
        [sys.executable, "-c", _CLI, "validate", "--result", str(ctx.result), "--data", str(ctx.data)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode == 2 and "manifest.json: is a symbolic link" in _line(run.stderr)
    assert _strays(tmp_path) == []

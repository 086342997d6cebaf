"""Run a robotcal command in child processes and SIGKILL them while they write (for test_kill.py).

Usage: ``python kill_harness.py FOLDER DATA MODEL TRIALS SEED [COMMAND]``, COMMAND one of
``identify`` (the default), ``validate``, ``report`` and ``simulate``. The harness imports
robotcal once and forks a child per trial, which runs the command with its own new output:

* ``identify ... --force --out FOLDER --seed K``: which result FOLDER holds is its seed;
* ``validate --result FOLDER --data dK.npz``: the ``data`` of ``FOLDER/validation.json``;
* ``report FOLDER`` after a validation on ``dK.npz``: the data that ``FOLDER/report.html`` names;
* ``simulate --seed K --out FOLDER/sim.npz``: the seed in the file.

Writing is slowed (a short sleep after each file) and the child tells the harness through a
pipe when it starts writing; the harness then kills it after a random delay spread over the
measured writing time (and a little beyond, so that some runs finish). After every kill it
checks the output (a result folder with :func:`robotcal.workflow._bundle.read_bundle`, the
manifest check) and prints one JSON line: whether it holds the old output or the new one.
"""

from __future__ import annotations

import json
import os
import select
import signal
import sys
import time

import numpy as np
import rich.progress  # noqa: F401
import scipy.linalg  # noqa: F401

import robotcal.apps.cli
import robotcal.identification._uncertainty  # noqa: F401
import robotcal.io._datafiles
import robotcal.io._files as files
import robotcal.io._loading  # noqa: F401
import robotcal.io._mjcf  # noqa: F401
import robotcal.io._urdf  # noqa: F401
import robotcal.report._html  # noqa: F401
import robotcal.simulation._mujoco  # noqa: F401
import robotcal.workflow._bundle  # noqa: F401  (imported before forking, so that children start at once)
import robotcal.workflow._calibrate  # noqa: F401
import robotcal.workflow._validate  # noqa: F401
from robotcal.core import RobotcalError

PAUSE = 0.004  # s after each file, so that kills land inside the writing phase
_notify = -1
_real_write = files._write_file
_real_exchange = files._exchange


def _tell() -> None:
    global _notify
    if _notify >= 0:
        os.write(_notify, b"w")
        os.close(_notify)
        _notify = -1


def _slow_write(path, data):
    _tell()
    _real_write(path, data)
    time.sleep(PAUSE)


def _slow_exchange(a, b):
    time.sleep(PAUSE)
    ok = _real_exchange(a, b)
    time.sleep(PAUSE)
    return ok


_real_publish = files.publish


def _slow_publish(tmp, path):
    time.sleep(25 * PAUSE)  # a single file (validate, report, simulate): kills land before its rename too
    _real_publish(tmp, path)
    time.sleep(PAUSE)


files._write_file = _slow_write
files._exchange = _slow_exchange
files.publish = _slow_publish


def _copy(data: str, seed: int) -> str:
    """The measurement file under the name ``d{seed}.npz`` (which validation.json then records)."""
    path = os.path.join(os.path.dirname(os.path.abspath(data)), f"d{seed}.npz")
    if not os.path.exists(path):
        os.link(data, path)
    return path


def command(name: str, folder: str, data: str, model: str, seed: int) -> list[str]:
    """The command line of one run writing the output ``seed`` (see the module docstring)."""
    if name == "identify":
        fit = ["--model", model, "--data", data, "--params", "joint_offsets,base,tool"]
        return ["identify", *fit, "--out", folder, "--seed", str(seed), "--force", "--quiet"]
    if name == "validate":
        return ["validate", "--result", folder, "--data", _copy(data, seed), "--quiet"]
    if name == "report":
        code = robotcal.apps.cli.main(command("validate", folder, data, model, seed))  # what the new report shows
        assert code == 0, code
        return ["report", folder, "--quiet"]
    return ["simulate", "--model", model, "--random", "6", "--seed", str(seed), "--out", f"{folder}/sim.npz", "--quiet"]


def held(name: str, folder: str) -> int:
    """The seed of the output on disk (raises RobotcalError when it is not complete)."""
    if name == "identify":
        return int(robotcal.workflow._bundle.read_bundle(folder).summary.seed)
    if name == "simulate":
        return int(robotcal.io._datafiles.read_native(f"{folder}/sim.npz")[0].meta["seed"])
    robotcal.workflow._bundle.read_bundle(folder)  # the folder itself stays complete
    if name == "validate":
        with open(f"{folder}/validation.json") as f:
            return int(os.path.basename(json.load(f)["data"])[1:-4])
    with open(f"{folder}/report.html") as f:
        page = f.read()
    if not page.endswith("</html>\n"):
        raise RobotcalError("report.html is cut short")
    return int(page.split("Validation on other data")[1].split(".npz")[0].rsplit("/d", 1)[1])


def run(name: str, folder: str, data: str, model: str, seed: int, kill_after: float | None) -> tuple[int | None, float]:
    """One run in a child; killed ``kill_after`` s after it starts writing (None: not killed)."""
    global _notify
    argv = command(name, folder, data, model, seed)
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child
        os.close(r)
        _notify = w
        try:
            code = robotcal.apps.cli.main(argv)
        except BaseException:  # pragma: no cover - reported through the exit status
            code = 99
        os._exit(code)
    os.close(w)
    ready, _, _ = select.select([r], [], [], 60.0)
    started = time.perf_counter()
    if not ready:
        os.kill(pid, signal.SIGKILL)
        raise RuntimeError("the child never started writing")
    os.read(r, 1)
    os.close(r)
    if kill_after is not None:
        time.sleep(kill_after)
        os.kill(pid, signal.SIGKILL)
    _, status = os.waitpid(pid, 0)
    elapsed = time.perf_counter() - started
    return (os.waitstatus_to_exitcode(status) if kill_after is None else None), elapsed


def main() -> int:
    folder, data, model, trials, seed = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4]), int(sys.argv[5])
    name = sys.argv[6] if len(sys.argv) > 6 else "identify"
    if name in ("validate", "report"):  # the result they read
        os.makedirs(folder, exist_ok=True)
        assert robotcal.apps.cli.main(command("identify", folder, data, model, 1) + ["--force"]) == 0
    elif name == "simulate":
        os.makedirs(folder, exist_ok=True)
    code, t_write = run(name, folder, data, model, 1000, None)  # the old output, complete
    if code != 0:
        print(json.dumps({"error": f"first run exited {code}"}))
        return 1
    current = 1000
    rng = np.random.default_rng(seed)
    # the delays: spread over the writing time and 30 % beyond it, stratified
    delays = (np.arange(trials) + rng.uniform(0, 1, trials)) / trials * 1.3 * t_write
    rng.shuffle(delays)
    for i, delay in enumerate(delays):
        new = 2000 + i
        run(name, folder, data, model, new, float(delay))
        try:
            k = held(name, folder)
            state = "old" if k == current else "new" if k == new else f"unexpected seed {k}"
        except RobotcalError as e:
            state = f"refused: {e}"
        if state == "new":
            current = new
        print(
            json.dumps(
                {
                    "trial": i,
                    "delay_s": float(delay),
                    "state": state,
                    "stray": sorted(n for n in os.listdir(folder) if n.startswith(".")),
                }
            ),
            flush=True,
        )
    code, _ = run(name, folder, data, model, 3000, None)  # a complete run afterwards cleans up
    parent, base = os.path.split(os.path.abspath(folder))
    left = sorted(n for n in os.listdir(parent) if n.startswith(f".{base}."))  # the lock file too
    left += sorted(n for n in os.listdir(folder) if n.startswith("."))
    print(
        json.dumps({"final_exit": code, "t_write_s": t_write, "left": left, "final_seed": held(name, folder)}),
        flush=True,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())

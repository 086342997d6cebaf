"""Run ``robotcal identify`` in child processes and SIGKILL them while they write (for test_kill.py).

Usage: ``python kill_harness.py FOLDER DATA MODEL TRIALS SEED``. The harness imports robotcal
once and forks a child per trial, which runs ``robotcal identify ... --force`` into FOLDER with
its own ``--seed``. Writing is slowed (a short sleep after each file) and the child tells the
harness through a pipe when it starts writing; the harness then kills it after a random delay
spread over the measured writing time (and a little beyond, so that some runs finish). After
every kill it checks the folder with :func:`robotcal.workflow._bundle.read_bundle` (the manifest check) and
prints one JSON line: which result the folder holds, the old or the new one.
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
import robotcal.io._datafiles  # noqa: F401
import robotcal.io._files as files
import robotcal.io._loading  # noqa: F401
import robotcal.io._mjcf  # noqa: F401
import robotcal.io._urdf  # noqa: F401
import robotcal.workflow._bundle  # noqa: F401  (imported before forking, so that children start at once)
import robotcal.workflow._calibrate  # noqa: F401
from robotcal.core._errors import RobotcalError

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


files._write_file = _slow_write
files._exchange = _slow_exchange


def run(folder: str, data: str, model: str, seed: int, kill_after: float | None) -> tuple[int | None, float]:
    """One identify run in a child; killed ``kill_after`` s after it starts writing (None: not killed)."""
    global _notify
    r, w = os.pipe()
    argv = [
        "identify",
        "--model",
        model,
        "--data",
        data,
        "--params",
        "joint_offsets,base,tool",
        "--out",
        folder,
        "--seed",
        str(seed),
        "--force",
        "--quiet",
    ]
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
    code, t_write = run(folder, data, model, 1000, None)  # the old result, complete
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
        run(folder, data, model, new, float(delay))
        try:
            b = robotcal.workflow._bundle.read_bundle(folder)
            held = b.summary["seed"]
            state = "old" if held == current else "new" if held == new else f"unexpected seed {held}"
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
    code, _ = run(folder, data, model, 3000, None)  # a complete run afterwards cleans up
    parent, name = os.path.split(os.path.abspath(folder))
    left = sorted(n for n in os.listdir(parent) if n.startswith(f".{name}.") and not n.endswith(".lock"))
    print(
        json.dumps(
            {
                "final_exit": code,
                "t_write_s": t_write,
                "left": left,
                "final_seed": robotcal.workflow._bundle.read_bundle(folder).summary["seed"],
            }
        ),
        flush=True,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())

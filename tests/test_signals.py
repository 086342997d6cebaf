"""SIGINT and SIGTERM at any moment of ``robotcal identify``: exit 130 or 143, one line, nothing partial.

Each run is the console script (:func:`robotcal.apps._entry.main`) in a child process, with a hook
that tells the test, through a pipe, when the child reaches the moment: while the command line
is being imported (an audit hook on that import), during the fit (the first identification) or
during the writes (the first file of the result folder). The test then sends the signal; the
hook holds the child there a while, so that the signal lands at that moment.
"""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import measure, perturbed
from robotcal import load_builtin, read_bundle
from robotcal.apps.cli import main
from robotcal.design import candidate_poses
from robotcal.io import write_native

CHILD = r"""
import os, sys, time
fd, at = int(os.environ["ROBOTCAL_TEST_FD"]), os.environ["ROBOTCAL_TEST_AT"]

def tell():
    os.write(fd, b"!")

if at == "import":  # the command line's own import (the handlers are installed before it)
    def hook(event, args):
        if event == "import" and args[0] == "robotcal.apps.cli":
            tell()
            time.sleep(0.5)
    sys.addaudithook(hook)
elif at == "fit":  # inside calibrate: the first identification starts, and each one is slowed
    import robotcal.workflow._auto as auto, robotcal.workflow._points as points  # the points flow's fits
    real_identify = points.identify
    def identify(*a, **k):
        tell()
        result = real_identify(*a, **k)
        time.sleep(0.2)
        return result
    auto.identify = points.identify = identify
elif at == "write":  # the result folder's files, each one slowed
    import robotcal.io._files as files
    real_write = files._write_file
    def write(path, data):
        tell()
        real_write(path, data)
        time.sleep(0.2)
    files._write_file = write

from robotcal.apps._entry import main
sys.exit(main())
"""

EXIT = {signal.SIGINT: (130, "robotcal: interrupted"), signal.SIGTERM: (143, "robotcal: terminated")}


@pytest.fixture(scope="module")
def data_file(tmp_path_factory) -> Path:
    model = load_builtin("ur5e")
    data = measure(perturbed(model, np.random.default_rng(1)), candidate_poses(model, 20, seed=2), 5e-5, 3)
    path = tmp_path_factory.mktemp("signals") / "m.npz"
    write_native(path, data, model)
    return path


def _interrupted(at: str, sig: signal.Signals, argv: list[str], repeat: int = 1) -> subprocess.CompletedProcess:
    """Run the console script with ``argv``, and send ``sig`` (``repeat`` times) when it reaches ``at``."""
    r, w = os.pipe()
    env = dict(os.environ, ROBOTCAL_TEST_FD=str(w), ROBOTCAL_TEST_AT=at, OPENBLAS_NUM_THREADS="1")
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD, *argv], env=env, pass_fds=(w,), stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    os.close(w)
    try:
        ready, _, _ = select.select([r], [], [], 120.0)
        assert ready, f"the child never reached {at}"
        os.read(r, 1)
        for _ in range(repeat):
            child.send_signal(sig)
        out, err = child.communicate(timeout=120)
    finally:
        os.close(r)
        if child.poll() is None:
            child.kill()
    return subprocess.CompletedProcess(child.args, child.returncode, out.decode(), err.decode())


def _strays(folder: Path) -> list[str]:
    """Temporary siblings of a result folder (the lock file is the result-folder code's own)."""
    return sorted(n for n in os.listdir(folder.parent) if n.startswith(f".{folder.name}.") and not n.endswith(".lock"))


def _identify(data: Path, out: Path, *more: str) -> list[str]:
    """Named parameters: one fit (not `auto`'s cross-validation) takes the signal as well, and sooner."""
    fit = ["--params", "joint_offsets,base,tool"]
    return ["identify", "--model", "ur5e", "--data", str(data), *fit, "--out", str(out), "--quiet", *more]


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("at", ["import", "fit", "write"])
def test_a_signal_stops_identify_with_its_status_and_no_output(tmp_path, data_file, at, sig):
    out = tmp_path / "res"
    run = _interrupted(at, sig, _identify(data_file, out))
    code, line = EXIT[sig]
    assert run.returncode == code, run.stderr
    assert run.stderr == line + "\n"  # one line, no traceback
    assert run.stdout == ""
    assert not out.exists() and _strays(out) == []


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_while_replacing_a_result_leaves_the_old_one(tmp_path, data_file, sig):
    out = tmp_path / "res"
    assert main(_identify(data_file, out, "--seed", "1")) == 0
    old = {p.name: p.read_bytes() for p in out.iterdir()}
    # twice: the second signal arrives while the first one unwinds, and is ignored
    run = _interrupted("write", sig, _identify(data_file, out, "--seed", "2", "--force"), repeat=2)
    code, line = EXIT[sig]
    assert run.returncode == code and run.stderr == line + "\n"
    assert {p.name: p.read_bytes() for p in out.iterdir()} == old  # the complete old result, byte for byte
    assert read_bundle(out).summary.seed == 1 and _strays(out) == []

"""The README's file workflow, with no chain option, on a folder of robot descriptions nobody here wrote.

Usage::

    PYTHONPATH=src python bench/public_files.py FOLDER [--out TABLE.md] [--exclude GLOB ...] [--timeout S]

Every ``.urdf`` and MJCF ``.xml`` under FOLDER (recursively; ``scene*.xml``, which only include a
robot, and xacro files are excluded by default) goes through the commands of README.md's
"Calibrating a real robot from files" block, as written there, with the file as ``--model`` and no
``--tip-link``, ``--tip-site`` or ``--repair-inertia``:

``poses`` (40 poses, marker 0,0,0.1), ``simulate`` (errors 1 mm / 1 mrad, 0.05 mm noise, a device
3 m away and turned 180 degrees), ``identify`` (default ``--params auto``), a second ``simulate`` of
the truth at 30 other poses (CSV in mm and degrees) and ``validate``.

A file goes *straight through* when every step exits 0. When ``simulate`` made an invalid inertia
consistent (the simulator needs it; the kinematic commands leave it out), the row says so, from
its warning. Otherwise the row names the first step that failed, its exit status and the first
line of its message.
The table (file, chain chosen, joints, outcome) is printed, and written to ``--out`` as markdown.
Meshes and textures are never needed; fetched files are not part of the project.
"""

from __future__ import annotations

import argparse
import fnmatch
import os
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

ROBOTCAL = [sys.executable, "-m", "robotcal.apps.cli"]


def _steps(model: str) -> list[tuple[str, list[str]]]:
    """The README's file workflow for ``model`` (run in a fresh folder)."""
    frame = ["--device-frame", "3,0,1,0,0,180"]
    return [
        ("poses", ["poses", "--model", model, "--count", "40", "--marker", "0,0,0.1", "--out", "poses.csv"]),
        (
            "simulate",
            ["simulate", "--model", model, "--errors", "1,1", "--poses", "poses.csv", "--noise-mm", "0.05"]
            + frame
            + ["--marker", "0,0,0.1", "--out", "meas.npz", "--truth", "truth.yaml"],
        ),
        ("identify", ["identify", "--model", model, "--data", "meas.npz", "--out", "res"]),
        (
            "simulate truth",
            ["simulate", "--model", "truth.yaml", "--random", "30", "--seed", "1", "--noise-mm", "0.05"]
            + frame
            + ["--out", "other.csv", "--length-unit", "mm", "--angle-unit", "deg"],
        ),
        (
            "validate",
            ["validate", "--result", "res", "--data", "other.csv", "--length-unit", "mm", "--angle-unit", "deg"],
        ),
    ]


def _chain(path: Path) -> tuple[str, str, str]:
    """(chain, joints, note) as the loader chooses them, or ("-", "-", error)."""
    from robotcal.core import RobotcalError, RobotcalNote
    from robotcal.io import load_robot

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            m = load_robot(path, kinematic=True)
        except RobotcalError as e:
            return "-", "-", " ".join(str(e).replace(str(path) + ": ", "").split())
    note = next((str(w.message) for w in caught if issubclass(w.category, RobotcalNote)), "")
    chain = m.description.split("chain ", 1)[-1]
    rule = note.split("): ", 1)[1].rsplit("; tip_link=", 1)[0] if "): " in note else ""
    return (
        chain,
        f"{m.n_joints}" + (f" (+{len(m.joints) - m.n_joints} mimic)" if len(m.joints) > m.n_joints else ""),
        rule,
    )


def _run(cmd: list[str], cwd: Path, timeout: float) -> tuple[int, str]:
    env = {**os.environ, "COLUMNS": "400"}
    try:
        p = subprocess.run(ROBOTCAL + cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env)
    except subprocess.TimeoutExpired:
        return -1, f"timed out after {timeout:g} s"
    err = [ln for ln in p.stderr.splitlines() if ln.startswith("robotcal: error:")]
    return p.returncode, (err[-1].removeprefix("robotcal: error: ") if err else " ".join(p.stderr.split()))


def workflow(path: Path, timeout: float) -> str:
    """The outcome of the README's file workflow on ``path``, in a temporary folder."""
    with tempfile.TemporaryDirectory() as tmp:
        repaired = False
        for name, cmd in _steps(str(path.resolve())):
            rc, msg = _run(cmd, Path(tmp), timeout)
            if rc != 0:
                return f"{name} exit {rc}: {msg[-300:]}"
            repaired |= name == "simulate" and "physically invalid inertial" in msg and "made consistent" in msg
        return "straight through" + (" (simulate made an inertia consistent)" if repaired else "")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("folder", type=Path)
    ap.add_argument("--out", type=Path, help="also write the table here (markdown)")
    ap.add_argument("--exclude", action="append", default=["scene*.xml", "*xacro*"], metavar="GLOB")
    ap.add_argument("--timeout", type=float, default=900.0, help="seconds per command (default: %(default)s)")
    args = ap.parse_args(argv)
    files = sorted(
        f
        for f in args.folder.rglob("*")
        if f.suffix.lower() in (".urdf", ".xml") and not any(fnmatch.fnmatch(f.name, g) for g in args.exclude)
    )
    rows = ["| file | chain chosen | joints | rule | outcome |", "|---|---|---|---|---|"]
    print(rows[0], flush=True)
    through = 0
    for f in files:
        t0 = time.perf_counter()
        chain, joints, rule = _chain(f)
        outcome = workflow(f, args.timeout) if chain != "-" else f"loading: {rule}"
        through += outcome.startswith("straight through")
        row = f"| {f.relative_to(args.folder)} | {chain} | {joints} | {rule if chain != '-' else ''} | {outcome} |"
        rows.append(row)
        print(row + f"  ({time.perf_counter() - t0:.0f} s)", flush=True)
    summary = f"{through} of {len(files)} files go straight through the README file workflow with no chain option."
    print(summary)
    if args.out:
        args.out.write_text("\n".join(rows + ["", summary]) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

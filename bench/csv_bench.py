"""CSV reading and the streamed identification: time and peak memory at 10^4, 10^5 and 10^6 rows (issues 8, 19).

Each size is written once (kuka-iiwa14: 7 joints and x, y, z at 17 significant digits, about 200
bytes a row; the positions of the arm with its d1..d7 1 mm off, 0.02 mm noise, in the base frame)
to a temporary folder. Then each of these runs in a fresh Python process, twice: once timed, with
the process's peak resident memory (``ru_maxrss``) and the resident memory after the imports, and
once under ``tracemalloc`` for the peak of what Python and numpy allocate (the tracing slows it, so
its time is not used):

* ``read``: ``robotcal.io.read_csv``, the whole file into memory;
* ``stream``: ``robotcal.io.stream_csv``, one pass over its chunks of 5,000 rows;
* ``identify in memory``: ``read_csv``, then ``identify_chunked`` on the arrays (d1..d7 and the tool point);
* ``identify streamed``: ``identify_chunked`` on the stream (``spill=True``, as ``robotcal identify
  --chunk-poses`` runs it): the first pass parses the file, the later ones read its spilled chunks.

Usage: ``python bench/csv_bench.py [ROWS ...]`` (default 10000 100000 1000000).
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

MODEL = "kuka-iiwa14"
PARAMS = "d1,d2,d3,d4,d5,d6,tool_x,tool_y,tool_z"  # d7 and tool_z are one direction: tool_z stands for both

CHILD = r"""
import json, resource, sys, time, tracemalloc
from robotcal import load_builtin
from robotcal.identification import identify_chunked
from robotcal.io import read_csv, stream_csv
path, what, traced, params = sys.argv[1], sys.argv[2], sys.argv[3] == "1", sys.argv[4]
model = load_builtin("kuka-iiwa14")
import robotcal.kinematics, robotcal.measure  # noqa: the imports, before the baseline
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
if traced:
    tracemalloc.start()
t0, c0 = time.perf_counter(), time.process_time()
out = {}
if what == "read":
    data, report = read_csv(path, model)
    out["rows"] = len(data)
elif what == "stream":
    s = stream_csv(path, model)
    out["rows"] = sum(len(c) for c in s())
elif what == "identify in memory":
    data, report = read_csv(path, model)
    fit = identify_chunked(model, data, params)
    out.update(rows=len(data), iterations=int(fit.iterations[0]), rms_mm=float(fit.rms[0]) * 1e3)
else:
    s = stream_csv(path, model, spill=True)
    fit = identify_chunked(model, s, params)
    out.update(rows=s.report.used, iterations=int(fit.iterations[0]), rms_mm=float(fit.rms[0]) * 1e3)
out["seconds"] = time.perf_counter() - t0
out["cpu_seconds"] = time.process_time() - c0
if traced:
    out["traced_mib"] = tracemalloc.get_traced_memory()[1] / 2**20
out["peak_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
out["after_imports_mib"] = base / 1024
print(json.dumps(out))
"""

RUNS = ("read", "stream", "identify in memory", "identify streamed")


def write_file(path: Path, rows: int, seed: int = 0) -> None:
    """A measurement CSV of ``rows`` distinct poses within the joint limits and their simulated positions (SI)."""
    from robotcal import load_builtin
    from robotcal.kinematics import stacked_positions

    model = load_builtin(MODEL)
    rng = np.random.default_rng(seed)
    lim = model.joint_limits
    truth = model.parameters.copy()
    for i in range(1, 8):
        truth[model.parameter_index(f"d{i}")] += 1e-3
    with open(path, "w", encoding="ascii") as f:
        f.write(",".join(list(model.joint_names) + ["x", "y", "z"]) + "\n")
        for start in range(0, rows, 50_000):
            k = min(50_000, rows - start)
            q = rng.uniform(0.9 * lim[:, 0], 0.9 * lim[:, 1], size=(k, model.n_joints))
            p = stacked_positions(model, q[None], truth[None])[0][0] + rng.normal(0.0, 2e-5, (k, 3))
            np.savetxt(f, np.hstack([q, p]), delimiter=",", fmt="%.17g")


def _child(path: Path, what: str, traced: bool) -> dict:
    args = [sys.executable, "-c", CHILD, str(path), what, "1" if traced else "0", PARAMS]
    out = subprocess.run(args, capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def main(argv: list[str]) -> int:
    sizes = [int(a) for a in argv] or [10_000, 100_000, 1_000_000]
    print(
        f"{'rows':>9} {'MB':>6}  {'run':<19} {'wall s':>7} {'CPU s':>6} {'CPU us/row':>10} {'peak RSS MiB':>12} "
        f"{'imports MiB':>11} {'traced MiB':>10}  iterations, RMS mm"
    )
    with tempfile.TemporaryDirectory() as d:
        for n in sizes:
            path = Path(d) / f"m{n}.csv"
            t0 = time.perf_counter()
            write_file(path, n)
            made = time.perf_counter() - t0
            for what in RUNS:
                r, t = _child(path, what, False), _child(path, what, True)
                assert r["rows"] == n == t["rows"]
                fit = f"  {r['iterations']}, {r['rms_mm']:.5f}" if "iterations" in r else ""
                print(
                    f"{n:>9} {path.stat().st_size / 1e6:>6.1f}  {what:<19} {r['seconds']:>7.2f} {r['cpu_seconds']:>6.2f} "
                    f"{r['cpu_seconds'] / n * 1e6:>10.1f} {r['peak_mib']:>12.0f} {r['after_imports_mib']:>11.0f} "
                    f"{t['traced_mib']:>10.1f}{fit}",
                    flush=True,
                )
            print(f"{'':>9} (file written in {made:.1f} s)", flush=True)
            path.unlink()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

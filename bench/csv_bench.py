"""CSV reading: time and peak memory at 10^4, 10^5 and 10^6 rows (issue 8).

Each size is written once (kuka-iiwa14: 7 joints and x, y, z, 17 significant digits, about
200 bytes a row) to a temporary folder, then read by ``robotcal.io._datafiles.read_csv`` in a fresh
Python process, which reports its wall time and its peak resident memory (``ru_maxrss``), and
the resident memory after the imports, before reading.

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

CHILD = r"""
import json, resource, sys, time
from robotcal import load_builtin
from robotcal.io._datafiles import read_csv
model = load_builtin("kuka-iiwa14")
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
t0 = time.perf_counter()
data, report = read_csv(sys.argv[1], model)
dt = time.perf_counter() - t0
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({"rows": len(data), "seconds": dt, "peak_mib": peak / 1024, "after_imports_mib": base / 1024}))
"""


def write_file(path: Path, rows: int, seed: int = 0) -> None:
    """A measurement CSV of ``rows`` distinct poses within the joint limits (SI)."""
    from robotcal import load_builtin

    model = load_builtin("kuka-iiwa14")
    rng = np.random.default_rng(seed)
    lim = model.joint_limits
    with open(path, "w", encoding="ascii") as f:
        f.write(",".join(list(model.joint_names) + ["x", "y", "z"]) + "\n")
        for start in range(0, rows, 100_000):
            k = min(100_000, rows - start)
            q = rng.uniform(0.9 * lim[:, 0], 0.9 * lim[:, 1], size=(k, model.n_joints))
            p = rng.uniform(-1.0, 1.0, size=(k, 3))
            np.savetxt(f, np.hstack([q, p]), delimiter=",", fmt="%.17g")


def main(argv: list[str]) -> int:
    sizes = [int(a) for a in argv] or [10_000, 100_000, 1_000_000]
    print(f"{'rows':>9} {'MB':>7} {'read s':>8} {'peak MiB':>9} {'imports MiB':>12}")
    with tempfile.TemporaryDirectory() as d:
        for n in sizes:
            path = Path(d) / f"m{n}.csv"
            t0 = time.perf_counter()
            write_file(path, n)
            made = time.perf_counter() - t0
            out = subprocess.run([sys.executable, "-c", CHILD, str(path)], capture_output=True, text=True, check=True)
            r = json.loads(out.stdout)
            assert r["rows"] == n
            print(
                f"{n:>9} {path.stat().st_size / 1e6:>7.1f} {r['seconds']:>8.2f} {r['peak_mib']:>9.0f} "
                f"{r['after_imports_mib']:>12.0f}   (file written in {made:.1f} s)",
                flush=True,
            )
            path.unlink()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

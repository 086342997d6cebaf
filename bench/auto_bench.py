"""``--params auto`` against one identification, in one process (issue 19: at most 3x).

The problem is bench/iiwa_problem.py (a KUKA iiwa 7 in modified DH, 1 mm / 1 mrad errors in its
28 row parameters, 0.02 mm noise), calibrated as ``calibrate(..., "auto")`` does: 25 % of the
poses held out, the device frame registered, then the choice of the parameter set by 5-fold
cross-validation on the fit poses. Timed, interleaved and repeated (min / median of the wall time):

- ``identify``: one identification of the chosen set on the fit poses (what ``calibrate`` then fits);
- ``auto, linearised``: the whole selection as shipped (:mod:`robotcal.workflow._fastcv`: one fit of
  the largest set, one QR per fold for every set);
- ``auto, refit``: the selection with every set refitted on every fold (the cross-validation before,
  ``FAST_CV = False``);
- ``calibrate auto`` and ``calibrate named``: the whole calibration with ``auto`` and with the chosen
  set given by name.

It checks that both selections choose the same set and prints each ratio to ``identify``. The script
runs itself a second time with ``OPENBLAS_NUM_THREADS=1`` (``--one-thread`` is that run), and prints
the machine's load. ``python bench/auto_bench.py [--poses 100,1000] [--repeat 7]``; run by `make bench`.
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
import iiwa_problem  # noqa: E402
from robotcal.identification import identify, register  # noqa: E402
from robotcal.workflow import _auto, _points, calibrate  # noqa: E402
from robotcal.workflow._frame import _frame_names  # noqa: E402


def selection(model: Any, data: Any, seed: int = 0) -> tuple[Any, Any, Any]:
    """``calibrate``'s inputs to the selection: the registered start, the fit poses and a call that selects."""
    split = _points._split(data, 0.25, None, seed)
    fit = data.subset(split.fit_idx)
    start = register(model, fit).apply(model)
    frames, held = _frame_names(start, False, False)

    def select(fast: bool) -> tuple[list[str], list[dict]]:
        _auto.FAST_CV = fast
        curve: list[dict] = []
        try:
            names = _auto._auto(start, fit, frames, False, seed, {}, lambda *a: None, curve, held)
        finally:
            _auto.FAST_CV = True
        return names, curve

    return start, fit, select


def timed(fn: Any) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def bench(n: int, repeat: int) -> None:
    p = iiwa_problem.make(n)
    start, fit, select = selection(p.model, p.fit)
    chosen, curve = select(True)
    refit_chosen, _ = select(False)
    if chosen != refit_chosen:
        raise SystemExit(
            f"{n} poses: the linearised selection chose {len(chosen)} parameters, the refit {len(refit_chosen)}"
        )
    methods = {r["method"] for r in curve}
    runs = {
        "identify (the chosen set)": lambda: identify(start, fit, chosen),
        "auto, linearised (shipped)": lambda: select(True),
        "auto, refit (before)": lambda: select(False),
        "calibrate auto": lambda: calibrate(p.model, p.fit, "auto"),
        "calibrate named": lambda: calibrate(p.model, p.fit, chosen),
    }
    times: dict[str, list[float]] = {k: [] for k in runs}
    for _ in range(repeat):
        for name, fn in runs.items():
            times[name].append(timed(fn))
    ref = times["identify (the chosen set)"]
    print(f"\n{n} poses ({len(fit)} fitted), {len(curve)} candidate sets ({', '.join(sorted(methods))}), "
          f"chosen {len(chosen)}, min / median of {repeat}:")  # fmt: skip
    print("| run | min ms | median ms | ratio to identify (min / median) |")
    print("|---|---|---|---|")
    for name, t in times.items():
        r_min, r_med = min(t) / min(ref), np.median(t) / np.median(ref)
        print(f"| {name} | {min(t) * 1e3:.1f} | {np.median(t) * 1e3:.1f} | {r_min:.2f} / {r_med:.2f} |")
    a, c = times["calibrate auto"], times["calibrate named"]
    print(f"calibrate auto / calibrate named: {min(a) / min(c):.2f} / {np.median(a) / np.median(c):.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--poses", default="100,1000")
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--one-thread", action="store_true", help="(the second run: OPENBLAS_NUM_THREADS=1)")
    args = ap.parse_args()
    threads = os.environ.get("OPENBLAS_NUM_THREADS", "default")
    print(f"## auto_bench: OPENBLAS_NUM_THREADS={threads}; {platform.machine()}, {os.cpu_count()} cores, "
          f"load {' '.join(f'{x:.1f}' for x in os.getloadavg())}, Python {platform.python_version()}, numpy {np.__version__}")  # fmt: skip
    for n in map(int, args.poses.split(",")):
        bench(n, args.repeat)
    if not args.one_thread:
        env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
        cmd = [sys.executable, __file__, "--poses", args.poses, "--repeat", str(args.repeat), "--one-thread"]
        subprocess.run(cmd, env=env, check=True)


if __name__ == "__main__":
    main()

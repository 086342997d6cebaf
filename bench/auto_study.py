"""``parameters="auto"`` on the UR5e case of issue 7: 20 poses, 0.5 mm of noise, joint-offset errors.

For each seed, calibrates with ``auto`` and reports how often it converged, how often its
held-out error was significantly worse than the frames-only model's (paired, 2 standard
errors), and the time taken. Run by `make bench`.

``--compare`` runs every seed twice, with the linearised cross-validation (as shipped,
:mod:`robotcal.workflow._fastcv`) and with every set refitted on every fold (``FAST_CV = False``, the
cross-validation before), and lists the seeds where the two choose differently, with each choice's
held-out RMS.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from robotcal import Measurements, forward_kinematics, load_builtin
from robotcal.design import candidate_poses
from robotcal.params import parameter_groups
from robotcal.workflow import _auto, calibrate


def study(seeds: int, fast: bool) -> list[tuple[int, bool, bool, float]]:
    """Per seed: the chosen set's size, converged, significantly worse than the frames, held-out RMS (m)."""
    model = load_builtin("ur5e")
    offsets = [model.parameter_index(n) for n in parameter_groups(model)["joint_offsets"]]
    out = []
    _auto.FAST_CV = fast
    try:
        for seed in range(seeds):
            phi = model.parameters.copy()
            phi[offsets] += np.random.default_rng(seed).normal(0, 1e-3, len(offsets))
            q = candidate_poses(model, 20, seed=100 + seed)
            clean = Measurements(q, forward_kinematics(model.with_parameters(phi), q)[:, :3, 3])
            c = calibrate(model, clean.with_noise(5e-4, seed=200 + seed), "auto", seed=seed)
            before, after = c.heldout_errors
            d = np.sum(after**2, axis=1) - np.sum(before**2, axis=1)
            worse = bool(d.mean() > 2 * d.std(ddof=1) / np.sqrt(d.size))
            size = next(r["count"] for r in c.cv_curve if r["chosen"])
            out.append((size, bool(c.result.converged), worse, float(np.sqrt(np.mean(np.sum(after**2, axis=1))))))
    finally:
        _auto.FAST_CV = True
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=30)
    ap.add_argument("--compare", action="store_true", help="also with refits; list the seeds that differ")
    args = ap.parse_args()
    runs = {"linearised": True, "refit": False} if args.compare else {"linearised": True}
    rows = {}
    for name, fast in runs.items():
        start = time.perf_counter()
        rows[name] = study(args.seeds, fast)
        r = rows[name]
        print(
            f"auto ({name}), UR5e, 20 poses, 0.5 mm, offset errors, {args.seeds} seeds: converged "
            f"{sum(x[1] for x in r)}/{args.seeds}, significantly worse than frames only {sum(x[2] for x in r)}/"
            f"{args.seeds}, mean held-out RMS {np.mean([x[3] for x in r]) * 1e3:.4f} mm, "
            f"{time.perf_counter() - start:.1f} s"
        )
    if args.compare:
        diff = [s for s in range(args.seeds) if rows["linearised"][s][0] != rows["refit"][s][0]]
        print(f"the choices differ in {len(diff)} of {args.seeds} seeds:")
        for s in diff:
            a, b = rows["linearised"][s], rows["refit"][s]
            print(f"  seed {s}: linearised {a[0]} parameters, {a[3] * 1e3:.4f} mm; refit {b[0]}, {b[3] * 1e3:.4f} mm")
        if diff:
            better = sum(rows["linearised"][s][3] <= rows["refit"][s][3] for s in diff)
            print(f"  the linearised choice is no worse on the held-out poses in {better} of {len(diff)}")


if __name__ == "__main__":
    main()

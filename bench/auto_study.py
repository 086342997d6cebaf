"""``parameters="auto"`` on the UR5e case of issue 7: 20 poses, 0.5 mm of noise, joint-offset errors.

For each seed, calibrates with ``auto`` and reports how often it converged, how often its
held-out error was significantly worse than the frames-only model's (paired, 2 standard
errors), and the time taken. Run by `make bench`.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from robotcal import Measurements, forward_kinematics, load_builtin
from robotcal.design import candidate_poses
from robotcal.params import parameter_groups
from robotcal.workflow import calibrate


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seeds", type=int, default=30)
    args = ap.parse_args()
    model = load_builtin("ur5e")
    offsets = [model.parameter_index(n) for n in parameter_groups(model)["joint_offsets"]]
    converged = worse = 0
    start = time.perf_counter()
    for seed in range(args.seeds):
        phi = model.parameters.copy()
        phi[offsets] += np.random.default_rng(seed).normal(0, 1e-3, len(offsets))
        q = candidate_poses(model, 20, seed=100 + seed)
        clean = Measurements(q, forward_kinematics(model.with_parameters(phi), q)[:, :3, 3])
        c = calibrate(model, clean.with_noise(5e-4, seed=200 + seed), "auto", seed=seed)
        converged += c.result.converged
        before, after = c.heldout_errors
        d = np.sum(after**2, axis=1) - np.sum(before**2, axis=1)
        worse += bool(d.mean() > 2 * d.std(ddof=1) / np.sqrt(d.size))
    print(
        f"auto, UR5e, 20 poses, 0.5 mm, offset errors, {args.seeds} seeds: converged {converged}/{args.seeds}, "
        f"significantly worse than frames only {worse}/{args.seeds}, {time.perf_counter() - start:.1f} s"
    )


if __name__ == "__main__":
    main()

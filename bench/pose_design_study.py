"""The demo's paper-versus-designed comparison over many seeds, not one.

For each seed, exactly what ``robotcal demo --seed S`` does beyond the paper: 14 poses of the
paper's sine trajectory and 14 poses designed by DETMAX (O1) from a fresh 2000-candidate pool,
each measured in MuJoCo with 0.05 mm of noise, d1..d7 identified from both. Reports the
distribution of the ratio of their parameter RMS errors and of the held-out errors: median and
10-90 % range. Run by `make bench`.
"""

from __future__ import annotations

import argparse

import numpy as np

from robotcal import load_builtin, load_builtin_as_built
from robotcal.apps.demo import (
    COMPARISON_NOISE_MM,
    DURATION_S,
    SAMPLE_DT_S,
    _pose_design_comparison,
    heldout_trajectory,
)
from robotcal.design import select_from_trajectory
from robotcal.simulation import Simulator, SineTrajectory


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seeds", type=int, default=100)
    args = ap.parse_args()
    nominal, truth = load_builtin("paper-arm"), load_builtin_as_built("paper-arm")
    sim = Simulator(truth)
    recorded = sim.run(SineTrajectory.paper(7), DURATION_S, SAMPLE_DT_S)
    held = sim.run(heldout_trajectory(7), DURATION_S, SAMPLE_DT_S)
    picks = select_from_trajectory(nominal, recorded, 14)
    ratio, held_paper, held_designed = [], [], []
    for seed in range(args.seeds):
        noise_seeds = np.random.SeedSequence(seed).spawn(4)  # as the demo does
        cmp, _ = _pose_design_comparison(
            nominal, sim, recorded, picks, held, "d*", 14, COMPARISON_NOISE_MM, noise_seeds[3], False
        )
        p, d = cmp["paper_poses"], cmp["designed_poses"]
        ratio.append(p["param_rms_error_mm"] / d["param_rms_error_mm"])
        held_paper.append(p["holdout_rms_mm"])
        held_designed.append(d["holdout_rms_mm"])

    def dist(v: list[float], fmt: str) -> str:
        lo, med, hi = np.percentile(v, [10, 50, 90])
        return f"median {med:{fmt}}, 10-90 % {lo:{fmt}}-{hi:{fmt}}"

    print(
        f"pose design, {COMPARISON_NOISE_MM} mm noise, {args.seeds} seeds: d RMS error paper / designed "
        f"{dist(ratio, '.0f')}x; held-out RMS paper {dist(held_paper, '.2f')} mm, designed "
        f"{dist(held_designed, '.3f')} mm (noise floor {np.sqrt(3) * COMPARISON_NOISE_MM:.3f} mm)"
    )


if __name__ == "__main__":
    main()

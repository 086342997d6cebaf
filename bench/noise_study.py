"""How often does the paper's pose set improve held-out accuracy under noise?

Simulates the demo's trajectories once, then for many noise seeds repeats the demo's
identification (14 poses of the paper's sine trajectory, d1..d7) and counts how often the
identified model beats the nominal model on the held-out trajectory. Run by `make bench`.
"""

from __future__ import annotations

import argparse

import numpy as np

from robotcal import identify, load_builtin, load_builtin_as_built
from robotcal.apps.demo import DURATION_S, SAMPLE_DT_S, heldout_trajectory
from robotcal.design import select_from_trajectory
from robotcal.simulation import Simulator, SineTrajectory
from robotcal.validation import compare


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seeds", type=int, default=200)
    ap.add_argument("--noise-mm", type=float, default=0.05)
    args = ap.parse_args()
    nominal, truth = load_builtin("paper-arm"), load_builtin_as_built("paper-arm")
    sim = Simulator(truth)
    paper = sim.run(SineTrajectory.paper(7), DURATION_S, SAMPLE_DT_S)
    held = sim.run(heldout_trajectory(7), DURATION_S, SAMPLE_DT_S)
    sigma = args.noise_mm * 1e-3
    wins, before, after, d_err = 0, [], [], []
    for seed in range(args.seeds):
        s_fit, s_val, _ = np.random.SeedSequence(seed).spawn(3)  # as the demo does
        fit, val = paper.with_noise(sigma, seed=s_fit), held.with_noise(sigma, seed=s_val)
        res = identify(nominal, fit.subset(select_from_trajectory(nominal, fit, 14)), "d*", prior="off")  # as the demo
        c = compare("heldout", {"nominal": nominal, "identified": res.calibrated_model(nominal)}, val)
        b, a = c.stats("nominal").rms, c.stats("identified").rms
        wins += a < b
        before.append(b)
        after.append(a)
        d_err.append(np.abs(res.identified - truth.parameters[[nominal.parameter_index(n) for n in res.names]]).max())
    print(
        f"paper poses, {args.noise_mm} mm noise, {args.seeds} seeds: identified beats nominal on the held-out "
        f"trajectory in {wins}/{args.seeds} ({100 * wins / args.seeds:.0f} %); held-out RMS median "
        f"{np.median(before) * 1e3:.2f} mm before, {np.median(after) * 1e3:.2f} mm after; "
        f"largest d error median {np.median(d_err) * 1e3:.2f} mm"
    )


if __name__ == "__main__":
    main()

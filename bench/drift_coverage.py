"""Do the drift rates' standard errors cover the truth 95 % of the time?

For each model and seed: ``robotcal simulate``'s study (random poses, 1 mm / 1 mrad as-built errors,
a length growing 5 um/K over a 20-30 degC warm-up, position noise), then the fit ``robotcal identify
--drift L --params all,drift`` runs (:func:`robotcal.workflow.calibrate`, a quarter of the poses held
out, the estimated prior), and, for comparison, the same fit with ``prior="off"``. The rate's z
score (identified - truth) / std is collected; the table gives the coverage of the 95 % interval
(|z| <= 1.96), the mean and the standard deviation of z.

Usage (the table of `docs/drift.md` came from these runs)::

    PYTHONPATH=src python bench/drift_coverage.py [--seeds 40] [--models ur5e:a2,paper-arm:d3,FILE.urdf:y3]
        [--noise-mm 0.01] [--poses 60] [--covariate temperature|time] [--profile warmup|ramp] [--device-frame]
        [--kinematic]
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np

from robotcal.io import load_robot
from robotcal.kinematics import forward_kinematics
from robotcal.model import Drift
from robotcal.simulation import DriftPlan, Noise, PointPlan, study
from robotcal.workflow import calibrate

RATES = {"temperature": 5e-6, "time": 25e-6 / 3600.0}
"""The simulated rates: 5 um/K (50 um over the 10 K warm-up), 25 um/h (50 um over the 2 h run)."""


def _z(arm, length: str, seed: int, variants: dict[str, dict], args: argparse.Namespace) -> dict:
    """The rate's z score of each fit variant for one simulated data set."""
    covariate = args.covariate
    truth = RATES[covariate]
    device = (3.0, 0.0, 1.0, 0.0, 0.0, np.pi) if args.device_frame else None  # simulate's --device-frame 3,0,1,0,0,180
    plan = PointPlan(random=args.poses, device_frame=device)
    s = study(arm, points=plan, errors=(1e-3, 1e-3), noise=Noise(position=args.noise_mm * 1e-3), seed=seed,
              date="2026-01-01", drift=DriftPlan(rates={length: truth}, covariate=covariate, profile=args.profile),
              marker=(0.0, 0.0, 0.1) if args.device_frame else None)  # fmt: skip
    data = s.data
    if args.kinematic:  # the truth's kinematics at the same poses and temperatures, Gaussian noise of another seed
        world = forward_kinematics(s.truth, data.q, covariates=data.covariate_values)[:, :3, 3]
        inv = np.eye(4) if s.device is None else np.linalg.inv(s.device)
        clean = world @ inv[:3, :3].T + inv[:3, 3]
        noise = np.random.default_rng(1000 + seed).normal(0.0, args.noise_mm * 1e-3, clean.shape)
        data = replace(data, position=clean + noise)
    model = arm.with_family(Drift(lengths=(length,), covariate=covariate))
    out = {}
    for name, opts in variants.items():
        c = calibrate(model, data, ["all", "drift"], seed=seed, **opts)
        r = c.result
        i = r.names.index(f"{length}_rate")
        out[name] = (r.identified[i] - truth) / r.std[i]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seeds", type=int, default=40)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--models", default="ur5e:a2,paper-arm:d3")
    ap.add_argument("--noise-mm", type=float, default=0.01)
    ap.add_argument("--poses", type=int, default=60)
    ap.add_argument("--covariate", default="temperature", choices=sorted(RATES))
    ap.add_argument("--profile", default="warmup", choices=["warmup", "ramp"])
    ap.add_argument("--device-frame", action="store_true", help="the guide's set-up: a device 3 m away, a 0.1 m marker")
    ap.add_argument("--kinematic", action="store_true", help="the truth's kinematics plus Gaussian noise, not MuJoCo's")
    args = ap.parse_args()
    variants = {"estimated prior (identify's default)": {}, "prior off": {"prior": "off"}}
    print("| model, rate | fit | coverage of 95 % | mean z | std z | fits |\n|---|---|---|---|---|---|")
    for item in args.models.split(","):
        name, length = item.rsplit(":", 1)
        t0, arm = time.process_time(), load_robot(name, repair_inertia=True)
        zs: dict[str, list[float]] = {v: [] for v in variants}
        for seed in range(args.first_seed, args.first_seed + args.seeds):
            for v, z in _z(arm, length, seed, variants, args).items():
                zs[v].append(z)
        for v, z in zs.items():
            z = np.asarray(z)
            cover = np.mean(np.abs(z) <= 1.96)
            print(
                f"| {arm.name} {length}_rate ({args.covariate}) | {v} | {cover:.1%} | {z.mean():+.2f} | {z.std(ddof=1):.2f} | {len(z)} |"
            )
        print(f"<!-- {name}: {time.process_time() - t0:.0f} s CPU -->", flush=True)


if __name__ == "__main__":
    main()

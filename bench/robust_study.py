"""Robust fitting under gross outliers: the figures behind docs/python.md (robust fitting) (run by `make bench`).

KUKA iiwa 14, 200 random poses, 0.05 mm noise, the identifiable base set of all parameters
with as-built errors in each; 5 % of the poses displaced by 5 mm in random directions.
Parameter error: RMS of (identified - as-built) in units of the parameter scales.
"""

from __future__ import annotations

import numpy as np

from robotcal import Measurements, forward_kinematics, identify, load_builtin
from robotcal.design import candidate_poses
from robotcal.params import ParameterSpace


def main(seeds: int = 5) -> None:
    model = load_builtin("kuka-iiwa14")
    q = candidate_poses(model, 200, seed=20)
    names = identify(model, Measurements(q, forward_kinematics(model, q)[:, :3, 3]), "all").names
    space = ParameterSpace.from_model(model)  # the robot's parameters and the device frame
    idx = [space.index(n) for n in names]
    scales = space.scales[idx]
    rng = np.random.default_rng(21)
    phi = space.nominal
    phi[idx] += np.where(scales > 0, rng.normal(0, 1, len(idx)) * scales, 0.0)
    truth = model.with_parameters(phi)
    exact = forward_kinematics(truth, q)[:, :3, 3]
    err = lambda r: np.sqrt(np.mean(((r.identified - phi[idx]) / scales) ** 2))  # noqa: E731
    ratios = {"linear": [], "huber": [], "cauchy": []}
    caught = false = 0
    for seed in range(seeds):
        clean = Measurements(q, exact).with_noise(5e-5, seed=seed)
        r = np.random.default_rng(100 + seed)
        bad = r.choice(len(q), 10, replace=False)
        d = r.normal(size=(10, 3))
        pos = clean.position.copy()
        pos[bad] += d / np.linalg.norm(d, axis=1)[:, None] * 5e-3
        dirty = Measurements(q, pos)
        e_clean = err(identify(model, clean, names))
        for loss in ratios:
            res = identify(model, dirty, names, loss=loss)
            ratios[loss].append(err(res) / e_clean)
            if loss == "cauchy":
                caught += int(res.outliers[bad].sum())
                false += int(res.outliers.sum() - res.outliers[bad].sum())
    for loss, v in ratios.items():
        print(
            f"{loss:7s}: parameter error on contaminated data / clean-data error, {seeds} seeds: "
            f"{min(v):.2f} to {max(v):.2f}"
        )
    print(f"cauchy flags: {caught}/{10 * seeds} displaced poses caught, {false}/{190 * seeds} clean poses flagged")


if __name__ == "__main__":
    main()

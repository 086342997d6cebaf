"""The paper reproduced end to end: model, MuJoCo measurement, Gauss-Newton, validation.

``robotcal demo`` (and ``make demo``) run :func:`run_paper_demo`. The as-built arm (the paper's
identified values, Table 3) is simulated; the nominal model (Table 1) is calibrated from 14 poses
of the paper's sine trajectory; both models are then compared on the paper's trajectory and on
a held-out trajectory with other amplitudes, frequencies and phases.

The as-built model is used for two things only: to build the simulator, and, after the fit, to
print the truth beside the identified values. The estimator sees the nominal model and the
measurements.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robotcal.core import DataError, MissingExtraError, is_length
from robotcal.design import candidate_poses, design_poses, position_sigma_min, select_from_trajectory
from robotcal.identification import AccuracyMap, IdentificationResult, accuracy_map, identify
from robotcal.io import load_as_built, load_model, resolve_model_path, write_json_atomic, write_text_atomic
from robotcal.measure import Measurements
from robotcal.model import RobotModel
from robotcal.validation import Comparison, compare, predicted_model_rms

try:  # the demo simulates and draws (the figures: _check_figures): robotcal[all]
    from robotcal.simulation import Simulator, SineTrajectory
except MissingExtraError:
    raise MissingExtraError("mujoco", needs="the paper demo needs", extra="all") from None

DURATION_S = 10.0
SAMPLE_DT_S = 0.1
N_POSES = 14
COMPARISON_NOISE_MM = 0.05
N_CANDIDATES = 2000


def heldout_trajectory(n: int) -> SineTrajectory:
    """The demo's held-out validation trajectory for n joints (:meth:`SineTrajectory.heldout`)."""
    return SineTrajectory.heldout(n)


@dataclass
class DemoOutcome:
    """What :func:`run_paper_demo` computed and wrote."""

    summary: dict[str, Any]
    result: IdentificationResult
    comparisons: dict[str, Comparison]
    files: list[Path]


def _table3(result: IdentificationResult, truth: dict[str, float]) -> str:
    names = result.names
    head = (
        "| | "
        + " | ".join(
            f"Link {n[1:]} [m]" if n[0] == "d" and n[1:].isdigit() else f"{n} [{u}]"
            for n, u in zip(names, result.units)
        )
        + " |"
    )
    sep = "|---" * (len(names) + 1) + "|"
    row = lambda label, vals: f"| {label} | " + " | ".join(f"{v:.4f}" for v in vals) + " |"  # noqa: E731
    lines = [
        "Table 3 (reproduced): initial, identified and as-built (simulated truth) parameter values.",
        "",
        head,
        sep,
        row("initial", result.initial),
        row("identified", result.identified),
        row("as-built (simulated truth)", [truth[n] for n in names]),
        "",
        "Identified values to full precision (SI) with standard errors: "
        + ", ".join(f"{n} = {v:.10f} ± {s:.2g}" for n, v, s in zip(names, result.identified, result.std)),
        "",
    ]
    return "\n".join(lines)


def run_paper_demo(
    out_dir: str | Path = "results/paper-arm",
    *,
    noise_mm: float = 0.0,
    seed: int = 0,
    model: str = "paper-arm",
    parameters: str = "d*",
    n_poses: int = N_POSES,
    strict: bool = False,
    progress: Callable[[str], None] | None = None,
) -> DemoOutcome:
    """Run the paper's four steps and write the results to ``out_dir``.

    Parameters
    ----------
    out_dir : str or Path
        Output folder; receives ``identified.json``, ``table3.md`` and PNG figures.
    noise_mm : float
        Standard deviation of the measurement noise per position axis, mm (added after the
        simulation, to identification and validation data alike).
    seed : int
        Seed of the noise; the same seed gives the same files bit for bit.
    model : str
        Built-in model name, or a YAML description with an ``as_built`` section.
    parameters : str
        Parameters to identify (names or patterns, see :func:`robotcal.params._groups.select_parameters`).
    n_poses : int
        Number of poses picked from the recorded trajectory.
    strict : bool
        Raise when the poses cannot determine every parameter (default: hold those at nominal).
    progress : callable, optional
        Called with a short text before each step.

    Returns
    -------
    DemoOutcome
    """
    if not np.isfinite(noise_mm) or noise_mm < 0:
        raise DataError(f"noise_mm= must be a non-negative number, got {noise_mm}")
    _check_figures()
    say, out = progress or (lambda _msg: None), Path(out_dir)
    noise_seeds = np.random.SeedSequence(seed).spawn(4)
    run = _run_paper_steps(model, noise_mm * 1e-3, noise_seeds, parameters, n_poses, strict, say)
    nominal, result = run.nominal, run.result
    truth = _truth_of(run)  # truth enters only here, for the report, after the fit
    summary = _summary(run, truth, noise_mm, seed)
    summary["validation"]["heldout_trajectory"] = run.heldout_trajectory.to_dict()

    # Beyond the paper: its 14 sine poses against 14 designed poses, at the same noise.
    say("designing poses and comparing them with the paper's")
    cmp_noise = noise_mm if noise_mm > 0 else COMPARISON_NOISE_MM
    design = (parameters, n_poses, cmp_noise, noise_seeds[3], strict)
    summary["pose_design"], results = _pose_design_comparison(
        nominal, run.simulator, run.recorded, run.picks, run.heldout_clean, *design
    )

    say(f"writing results to {out}")
    maps = {label: accuracy_map(nominal, res, 1000, seed=seed) for label, res in results.items()}
    files = _write_outputs(out, run, summary, truth, maps, cmp_noise)
    return DemoOutcome(summary, result, run.comparisons, files)


def _write_outputs(
    out: Path, run: _PaperRun, summary: dict, truth: dict[str, float], maps: dict[str, AccuracyMap], cmp_noise: float
) -> list[Path]:
    """The demo's files: identified.json, table3.md and the figures."""
    json_file = write_json_atomic(out / "identified.json", summary)
    return [json_file, write_text_atomic(out / "table3.md", _table3(run.result, truth))] + _write_figures(
        out, run, maps, cmp_noise
    )


def _truth_of(run: _PaperRun) -> dict[str, float]:
    """The simulated truth of the identified parameters (for the report only, after the fit)."""
    truth_model = run.simulator.robot
    values = dict(zip(truth_model.parameter_names, truth_model.parameters)) | truth_model.setup_values(run.nominal)
    return {name: float(values[name]) for name in run.result.names}


@dataclass(kw_only=True)
class _PaperRun:
    """Steps 1-4 of the paper: the robots, the recordings, the fit and its validation."""

    nominal: RobotModel
    simulator: Simulator
    recorded: Measurements
    measured: Measurements
    picks: NDArray[np.intp]
    result: IdentificationResult
    comparisons: dict[str, Comparison]
    heldout_trajectory: SineTrajectory
    heldout_clean: Measurements
    predicted: dict[str, float]


def _run_paper_steps(
    model: str,
    sigma: float,
    noise_seeds: list[np.random.SeedSequence],
    parameters: str,
    n_poses: int,
    strict: bool,
    say: Callable[[str], None],
) -> _PaperRun:
    """Model, measure along the paper's trajectory, identify from its poses, validate (noise ``sigma``, m)."""
    # Step 1: modelling. The nominal model is what we calibrate; the as-built one is simulated.
    path = resolve_model_path(model)
    nominal = load_model(path)
    simulator = Simulator(load_as_built(path))
    n = nominal.n_joints

    # Step 2: measurement along the paper's trajectory, every joint sin(t).
    say("simulating the paper's sine trajectory in MuJoCo")
    recorded = simulator.run(SineTrajectory.paper(n), DURATION_S, SAMPLE_DT_S)
    measured = recorded.with_noise(sigma, seed=noise_seeds[0]) if sigma > 0 else recorded
    picks = select_from_trajectory(nominal, measured, n_poses)

    # Step 3: identification (the paper: d1..d7 from 14 poses).
    say(f"identifying {parameters} by Gauss-Newton")
    # The paper measures positions only (3 N equations), though MuJoCo gives orientations too,
    # and fits every d that its poses can tell apart (prior="off"), however poorly.
    result = identify(
        nominal,
        measured.subset(picks),
        parameters,
        use_orientation=False,
        unidentifiable="error" if strict else "reduce",
        prior="off",
    )
    calibrated = result.calibrated_model(nominal)

    # Step 4: validation on the paper's trajectory and on a held-out one.
    say("validating on the paper's and a held-out trajectory")
    models = {"nominal": nominal, "identified": calibrated}
    comparisons = {"paper": compare("paper", models, measured)}
    heldout_traj = heldout_trajectory(n)
    heldout_clean = simulator.run(heldout_traj, DURATION_S, SAMPLE_DT_S)
    heldout = heldout_clean.with_noise(sigma, seed=noise_seeds[1]) if sigma > 0 else heldout_clean
    comparisons["heldout"] = compare("heldout", models, heldout)
    predicted = {key: predicted_model_rms(nominal, result, comp.data.q) for key, comp in comparisons.items()}
    return _PaperRun(
        nominal=nominal,
        simulator=simulator,
        recorded=recorded,
        measured=measured,
        picks=picks,
        result=result,
        comparisons=comparisons,
        heldout_trajectory=heldout_traj,
        heldout_clean=heldout_clean,
        predicted=predicted,
    )


def _check_figures() -> None:
    """Before the work: the figures need matplotlib (imported here only, so that ``robotcal simulate
    --trajectory heldout``, which uses :func:`heldout_trajectory`, needs MuJoCo alone)."""
    try:
        from robotcal.report import plot_convergence  # noqa: F401 (its module imports matplotlib)
    except MissingExtraError:
        raise MissingExtraError("matplotlib", needs="the paper demo needs", extra="all") from None


def _write_figures(out: Path, run: _PaperRun, maps: dict[str, AccuracyMap], cmp_noise: float) -> list[Path]:
    """The demo's PNG figures: both validations, the convergence, the accuracy maps."""
    from robotcal.report import plot_accuracy_maps, plot_comparison, plot_convergence

    return [
        plot_comparison(
            run.comparisons["paper"],
            out / "validation_paper.png",
            "Paper trajectory (q_i = sin t): simulation vs models",
        ),
        plot_comparison(
            run.comparisons["heldout"],
            out / "validation_heldout.png",
            "Held-out trajectory (other amplitudes, frequencies, phases)",
        ),
        plot_convergence(run.result, out / "convergence.png"),
        plot_accuracy_maps(
            maps,
            out / "accuracy_map.png",
            f"Predicted tool-position uncertainty over the workspace ({cmp_noise:g} mm measurement noise)",
        ),
    ]


def _summary(run: _PaperRun, truth: dict[str, float], noise_mm: float, seed: int) -> dict[str, Any]:
    result, recorded, measured, picks = run.result, run.recorded, run.measured, run.picks
    res = result.to_dict()
    for p in res["parameters"]:
        p["truth"] = truth[p["name"]]
        p["error"] = p["identified"] - p["truth"]
    tracking = recorded.tracking_error()
    assert tracking is not None and measured.time is not None  # the simulator records commands and times
    vals = {}
    for key, comp in run.comparisons.items():
        b, a = comp.stats("nominal"), comp.stats("identified")
        vals[key] = {
            "samples": b.count,
            "rms_before_mm": b.rms * 1e3,
            "rms_after_mm": a.rms * 1e3,
            "max_before_mm": b.max * 1e3,
            "max_after_mm": a.max * 1e3,
            "mean_before_mm": b.mean * 1e3,
            "mean_after_mm": a.mean * 1e3,
            "predicted_model_rms_mm": run.predicted[key] * 1e3,
        }
    headline: dict[str, Any] = dict(vals["heldout"])
    headline["trajectory"] = "heldout"
    headline["trajectories"] = vals
    # Position noise adds sqrt(3) sigma to an error norm even for a perfect model.
    headline["noise_floor_rms_mm"] = float(np.sqrt(3.0) * noise_mm)
    return {
        "model": run.nominal.name,
        "parameters": res["parameters"],
        "iterations": res["iterations"],
        "status": res["status"],
        "message": res["message"],
        "warnings": res["warnings"],
        "unidentifiable": res["unidentifiable"],
        "identifiability": res["identifiability"],
        "rms_residual_mm": res["rms_residual_m"] * 1e3,
        "singular_values": res["singular_values"],
        "condition_number": res["condition_number"],
        "history": res["history"],
        "validation": headline,
        "poses": {
            "count": int(len(picks)),
            "indices": picks.tolist(),
            "times_s": measured.time[picks].tolist(),
            "sigma_min_m_per_rad": position_sigma_min(run.nominal, measured.q[picks]).tolist(),
        },
        "measurement": {
            "simulator": recorded.meta.get("source"),
            "mujoco_version": recorded.meta.get("mujoco_version"),
            "timestep_s": recorded.meta.get("timestep_s"),
            "duration_s": DURATION_S,
            "sample_dt_s": SAMPLE_DT_S,
            "samples": len(recorded),
            "tracking_error_rms_mrad": (np.sqrt(np.mean(tracking**2, axis=0)) * 1e3).tolist(),
            "tracking_error_max_mrad": float(np.abs(tracking).max() * 1e3),
        },
        "noise_mm": noise_mm,
        "seed": seed,
    }


def _pose_design_comparison(
    nominal: RobotModel,
    simulator: Simulator,
    recorded: Measurements,
    picks: NDArray[np.intp],
    heldout_clean: Measurements,
    parameters: str,
    n_poses: int,
    noise_mm: float,
    seed: np.random.SeedSequence,
    strict: bool,
) -> tuple[dict[str, Any], dict[str, IdentificationResult]]:
    """Identify from the paper's poses and from designed poses at the same noise; compare."""
    sigma = noise_mm * 1e-3
    s_paper, s_designed, s_heldout, s_candidates = seed.spawn(4)
    heldout = heldout_clean.with_noise(sigma, seed=s_heldout)
    cand_seed = int(s_candidates.generate_state(1)[0])
    pool = candidate_poses(nominal, N_CANDIDATES, seed=cand_seed)
    plan = design_poses(nominal, pool, n_poses, parameters, criterion="O1")
    fits = {
        "paper_poses": recorded.subset(picks).with_noise(sigma, seed=s_paper),
        "designed_poses": simulator.settle(plan.q).with_noise(sigma, seed=s_designed),
    }
    robot = simulator.robot
    truth = dict(zip(robot.parameter_names, robot.parameters)) | robot.setup_values(nominal)
    out: dict[str, Any] = {
        "noise_mm": noise_mm,
        "criterion": "O1",
        "candidates": N_CANDIDATES,
        "candidate_seed": cand_seed,
        "designed_q": plan.q.tolist(),
    }
    results = {}
    for label, data in fits.items():
        res = identify(
            nominal,
            data,
            parameters,
            use_orientation=False,
            unidentifiable="error" if strict else "reduce",
            prior="off",
        )
        results[label] = res
        report = res.identifiability
        assert report is not None  # identify() always reports it
        err = res.identified - np.array([truth[n] for n in res.names])
        lengths = [i for i, u in enumerate(res.units) if is_length(u)]
        cmp = compare("heldout", {"identified": res.calibrated_model(nominal)}, heldout)
        out[label] = {
            "poses": len(data),
            "param_rms_error_mm": float(np.sqrt(np.mean(err[lengths] ** 2)) * 1e3) if lengths else None,
            "param_max_error_mm": float(np.abs(err[lengths]).max() * 1e3) if lengths else None,
            "holdout_rms_mm": cmp.stats("identified").rms * 1e3,
            "condition_number": res.condition_number,
            "O1": report.observability["O1"],
            "observability": report.observability,
            "accuracy_map": accuracy_map(nominal, res, 1000, seed=0).to_dict(),
        }
    return out, results

"""The dynamic identification's part of the report: held-out torques, their residual spectrum, the base parameters.

:func:`dynamics_sections` reads the ``dynamics`` entry of ``result.json`` (``robotcal dynamics``,
:func:`robotcal.workflow.simulated_dynamics`) and the held-out torques of ``report_data.npz``
(:mod:`robotcal.workflow._dynamic_arrays`), and renders:

* the held-out torque RMS per joint, in N m and relative to the measured RMS, for the plain fit, the
  physically consistent one and the identified MJCF simulated again (when they were made), and the
  noise level it is judged against;
* measured against predicted torque per joint along the held-out samples;
* the residual's spectrum per joint (Welch's power spectral density, :func:`scipy.signal.welch`, Hann
  windows of up to 256 samples, half overlapping), with the filter's cut-off: white noise is flat,
  an unmodelled effect shows as a peak at its frequency;
* the base parameters with their standard errors (and what each stands for), beside the physically
  consistent fit's value of the same combination, the constraints that bound and the margin;
* for a simulated twin, the truth against the estimate (validation only).
"""

from __future__ import annotations

import html
from collections.abc import Mapping
from typing import Any

import numpy as np

from robotcal.core import MissingExtraError
from robotcal.workflow import ResultSummary

try:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
except ImportError as _e:  # the [report] extra
    raise MissingExtraError("matplotlib", str(_e)) from None

WELCH_SEGMENT = 256
"""Longest Welch segment, samples (fewer when the held-out part is shorter)."""

_LABELS = {"calibrated": "plain fit", "physical": "physically consistent fit", "resimulated": "MJCF simulated again"}


def _rms_table(dyn: Mapping[str, Any], table: Any) -> list[str]:
    keys = [k for k in _LABELS if isinstance(dyn.get(k), Mapping) and "torque_rms" in dyn[k]]
    if not keys:
        return []
    joints = list(dyn[keys[0]]["joints"])
    rows = [
        [_LABELS[k]] + [f"{a:.3g} ({100 * r:.2g} %)" for a, r in zip(dyn[k]["torque_rms"], dyn[k]["relative_rms"])]
        for k in keys
    ]
    noise = (dyn.get("plan") or {}).get("torque_noise_nm")
    said = f" The simulated torque noise was {noise:g} N m per joint (white, before filtering)." if noise else ""
    return [
        f"<p>Held-out torque RMS per joint, N m (relative to the measured torque's RMS), on "
        f"{dyn.get('held_out_samples', '?')} held-out samples.{html.escape(said)}</p>",
        table(["model", *joints], rows),
    ]


def _torque_figure(
    t: np.ndarray, meas: np.ndarray, pred: np.ndarray, phys: np.ndarray | None, joints: list[str]
) -> Any:
    n = meas.shape[1]
    fig, axes = plt.subplots(n, 1, figsize=(9, 1.7 * n + 0.6), sharex=True, squeeze=False)
    for c, ax in enumerate(axes[:, 0]):
        ax.plot(t, meas[:, c], color="black", lw=2.2, alpha=0.45, label="measured")
        rms = float(np.sqrt(np.mean((meas[:, c] - pred[:, c]) ** 2)))
        ax.plot(t, pred[:, c], "--", color="tab:blue", lw=1.2, label=f"predicted (RMS error {rms:.3g})")
        if phys is not None:
            r2 = float(np.sqrt(np.mean((meas[:, c] - phys[:, c]) ** 2)))
            ax.plot(t, phys[:, c], ":", color="tab:green", lw=1.4, label=f"physical fit ({r2:.3g})")
        ax.set_ylabel(f"{joints[c]}\n[N m]", fontsize=8)
        ax.legend(fontsize=7, loc="upper right")
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    fig.tight_layout()
    return fig


def residual_spectrum(residual: np.ndarray, fs: float) -> tuple[np.ndarray, np.ndarray]:
    """Welch's power spectral density of each column of ``residual`` (N, n), N m, sampled at ``fs`` Hz.

    Returns
    -------
    f : ndarray, shape (F,)
        Hz.
    psd : ndarray, shape (F, n)
        (N m)^2 / Hz; its integral over f is the residual's variance.
    """
    from scipy.signal import welch

    seg = int(min(WELCH_SEGMENT, len(residual)))
    f, p = welch(residual, fs=fs, nperseg=seg, axis=0, detrend="constant")
    return f, p


def _spectrum_figure(t: np.ndarray, residual: np.ndarray, joints: list[str], cutoff: float | None) -> Any:
    dt = np.diff(t)
    fs = 1.0 / float(np.median(dt)) if len(dt) and np.median(dt) > 0 else 1.0
    f, p = residual_spectrum(residual, fs)
    fig, ax = plt.subplots(figsize=(9, 3.8))
    for c in range(residual.shape[1]):
        ax.semilogy(f[1:], np.maximum(p[1:, c], 1e-30), lw=1.1, label=joints[c])
    if cutoff:
        ax.axvline(cutoff, color="gray", ls="--", lw=1, label=f"filter cut-off {cutoff:g} Hz")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("residual PSD [(N m)$^2$/Hz]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, ncol=4, loc="upper right")
    fig.tight_layout()
    return fig


def _parameter_rows(s: ResultSummary, phys: Mapping[str, Any]) -> list[list[Any]]:
    base = set((s.identifiability or {}).get("base") or [])
    values = phys.get("base_values") or {}
    rows = []
    for p in s.parameters:
        if p.name not in base:
            continue
        rel = abs(p.std / p.identified) if p.identified else float("inf")
        row = [p.name, p.stands_for or "", p.unit, f"{p.identified:.6g}", f"{p.std:.3g}", f"{100 * rel:.3g} %"]
        rows.append(row + ([f"{values[p.name]:.6g}" if p.name in values else ""] if values else []))
    return rows


def _motor_terms(dyn: Mapping[str, Any]) -> list[str]:
    """The coupled wrist's motor terms as ``robotcal dynamics`` stated them (``dynamics.motor_terms``), if any."""
    mt = dyn.get("motor_terms")
    if not isinstance(mt, Mapping):
        return []
    which = "; ".join(f"motor {m} turns with {', '.join(mt['joints'][f'motor{m}'])}" for m in mt["motors"])
    did = f"added {', '.join(mt.get('parameters', []))}: {mt['rule']}" if mt.get("added") else mt["rule"]
    out = [f"<p>Coupled wrist: {html.escape(which)}; {html.escape(did)}.</p>"]
    pm = mt.get("held_out_per_motor")
    if isinstance(pm, Mapping):
        rows = ", ".join(f"{m} {100 * r:.2g} %" for m, r in zip(pm["motors"], pm["relative_rms"]))
        out.append(f"<p>Held-out relative RMS per motor (the logged efforts): {html.escape(rows)}.</p>")
    return out + [f"<p>Note: {html.escape(n)}.</p>" for n in mt.get("extrapolated", [])]


def _parameters(s: ResultSummary, dyn: Mapping[str, Any], table: Any) -> list[str]:
    got = dyn.get("physical")
    phys: Mapping[str, Any] = got if isinstance(got, Mapping) else {}
    head = ["base parameter", "stands for", "unit", "identified", "std", "relative std"]
    head += ["physical fit"] if phys.get("base_values") else []
    parts = [
        "<h3>Base parameters</h3>",
        "<p>The identifiable base set (pivoted QR of the scaled, whitened regressor); each estimates the "
        "parameter plus the combination of held ones it stands for. Standard errors are the weighted fit's.</p>",
        *_motor_terms(dyn),
        table(head, _parameter_rows(s, phys), left=2),
    ]
    if phys:
        bound = ", ".join(phys.get("active_constraints") or []) or "none"
        margin = phys.get("margin")
        parts.append(
            "<p>Physically consistent fit: every link a rigid body (log-Cholesky pseudo-inertia"
            + (
                f", kept inside by the margin {margin:g}: principal moments A + B - C &ge; {2 * margin:.1g} C"
                if margin
                else ""
            )
            + f"), viscous and Coulomb friction and armature (a coupled motor's too) &ge; 0. Binding constraints: {html.escape(bound)}. "
            f"Prior weight {phys.get('regularisation')}, {html.escape(str(phys.get('prior_rule', '')))}; solver: "
            f"{html.escape(str(phys.get('status', '')))}</p>"
        )
    return parts


def _validation(dyn: Mapping[str, Any], table: Any) -> list[str]:
    v = dyn.get("validation_against_truth")
    if not isinstance(v, Mapping):
        return []
    rows = []
    for key, label in (("viscous_nm_s_per_rad", "viscous [N m s/rad]"), ("coulomb_nm", "Coulomb [N m]")):
        if isinstance(v.get(key), Mapping):
            rows += [[f"{label}, {w}", *(f"{x:.4g}" for x in v[key][w])] for w in ("truth", "identified")]
    for key in ("calibrated_rms_against_noise_free_nm", "physical_rms_against_noise_free_nm"):
        if key in v:
            rows.append([key.split("_rms")[0] + ": held-out RMS against the noise-free torque [N m]",
                         *(f"{x:.3g}" for x in v[key])])  # fmt: skip
    joints = list((dyn.get("calibrated") or {}).get("joints") or [])
    b = v.get("base_parameters")
    said = (
        f" Base parameters against the truth's combinations: {100 * b['within_2_std']:.3g} % within 2 standard "
        f"errors, at most {b['max_abs_z']:.3g}."
        if isinstance(b, Mapping) and "max_abs_z" in b
        else ""
    )
    return [
        "<h3>Against the simulated truth (validation only)</h3>",
        f"<p>{html.escape(str(v.get('note', '')) + '.' + said)}</p>",
        table(["", *joints], rows),
    ]


def dynamics_sections(s: ResultSummary, arrays: Mapping[str, np.ndarray], table: Any, png: Any, img: Any) -> list[str]:
    """The report's dynamics sections (see the module); [] without a ``dynamics`` entry.

    ``table``, ``png`` and ``img`` are the report's helpers (an HTML table of rows, a figure as a data
    URI, a figure element).
    """
    dyn = s.extra.get("dynamics")
    if not isinstance(dyn, Mapping):
        return []
    parts = ["<h2>Dynamics: joint torques on the held-out samples</h2>"]
    parts += _rms_table(dyn, table)
    if "dynamics_measured" in arrays and len(arrays["dynamics_measured"]) > 1:
        t, meas, pred = arrays["dynamics_time"], arrays["dynamics_measured"], arrays["dynamics_predicted"]
        joints = list((dyn.get("calibrated") or {}).get("joints") or [f"joint {c + 1}" for c in range(meas.shape[1])])
        phys = arrays.get("dynamics_physical")
        parts.append(img(png(_torque_figure(t, meas, pred, phys, joints)), "measured and predicted torque per joint"))
        cutoff = (dyn.get("filter") or {}).get("cutoff_hz")
        parts.append(
            img(
                png(_spectrum_figure(t, meas - pred, joints, cutoff)),
                "residual spectrum per joint (measured minus predicted, Welch PSD): flat is white noise",
            )
        )
    parts += _parameters(s, dyn, table)
    parts += _validation(dyn, table)
    return parts

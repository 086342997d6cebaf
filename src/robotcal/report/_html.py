"""A calibration report a person can read: one self-contained HTML file.

``robotcal report DIR`` reads the result bundle in ``DIR`` (:func:`robotcal.workflow._bundle.read_bundle`,
which checks every file against the folder's manifest; written by ``robotcal identify`` or by
:func:`robotcal.workflow._bundle.write_bundle` from Python) and writes ``DIR/report.html``: the outcome
and every warning, what was fitted (positions, orientations) with each noise level, held-out
accuracy before and after with 95 % confidence intervals and error histograms (or, with no
held-out poses, the fit residuals, labelled as such), a later validation when one was made,
the parameters with their uncertainty,
identifiability (rank, condition number, observability, what was held and what absorbs it),
the correlation matrix, residuals per pose and per axis with outlier flags, the
cross-validation curve, the paper-style trajectory plots when the data are a trajectory, and
the task-space accuracy map. Figures are PNG embedded as data URIs; the page loads nothing
from anywhere.
"""

from __future__ import annotations

import base64
import html
import io
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from robotcal.core import DataError, MissingExtraError, display_unit, from_si, is_length
from robotcal.identification import measurement_type
from robotcal.io import check_derived_file, folder_lock, write_text_atomic
from robotcal.report._dynamics import dynamics_sections
from robotcal.report._plots import deflection_figure
from robotcal.report._streamed import render_streamed
from robotcal.validation import NO_INTERVAL, VERDICTS, describe_noise, format_interval
from robotcal.workflow import (
    AccuracySummary,
    Bundle,
    CvPoint,
    ErrorComparison,
    Holdout,
    Outliers,
    ResultSummary,
    StreamedResult,
    read_result,
)

try:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
except ImportError as _e:  # the [report] extra
    raise MissingExtraError("matplotlib", str(_e)) from None

_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}
h1{font-size:1.6em} h2{font-size:1.25em;border-bottom:1px solid #ddd;padding-bottom:.2em;margin-top:1.6em}
table{border-collapse:collapse;margin:.6em 0;font-size:.92em} th,td{border:1px solid #ddd;padding:.25em .6em;text-align:right}
th{background:#f4f4f4} td.l,th.l{text-align:left} .ok{color:#16692b} .bad{color:#a11} .warn{background:#fff6d6;border-left:4px solid #e0a800;padding:.4em .8em;margin:.3em 0}
img{max-width:100%;height:auto;border:1px solid #eee} .muted{color:#666;font-size:.9em} code{background:#f4f4f4;padding:0 .2em}
"""


def _png(fig: Any) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, bbox_inches="tight")
    plt.close(fig)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def _img(uri: str, alt: str) -> str:
    return f'<figure><img src="{uri}" alt="{html.escape(alt)}"><figcaption class="muted">{html.escape(alt)}</figcaption></figure>'


def _table(head: list[str], rows: list[list[Any]], left: int = 1) -> str:
    th = "".join(f'<th class="{"l" if i < left else ""}">{html.escape(str(h))}</th>' for i, h in enumerate(head))
    body = "".join(
        "<tr>"
        + "".join(f'<td class="{"l" if i < left else ""}">{html.escape(str(c))}</td>' for i, c in enumerate(r))
        + "</tr>"
        for r in rows
    )
    return f"<table><thead><tr>{th}</tr></thead><tbody>{body}</tbody></table>"


def _fmt(v: float, unit: str) -> tuple[str, str]:
    """Value in the unit a person reads (mm, deg, % for a gain; see :mod:`robotcal.core._units`) and that unit."""
    return f"{from_si(v, unit):.{4 if is_length(unit) else 5}f}", display_unit(unit)


def _histograms(
    before: np.ndarray,
    after: np.ndarray,
    what: str = "held-out poses",
    labels: tuple[str, str] = ("before (frames fitted)", "after calibration"),
) -> str:
    fig, ax = plt.subplots(figsize=(7, 3.2))
    eb, ea = np.linalg.norm(before, axis=1) * 1e3, np.linalg.norm(after, axis=1) * 1e3
    hi = max(float(eb.max(initial=0)), float(ea.max(initial=0)), 1e-9)
    bins = np.linspace(0, hi, 30).tolist()
    ax.hist(eb, bins=bins, alpha=0.6, color="tab:red", label=f"{labels[0]}: RMS {np.sqrt(np.mean(eb**2)):.3g} mm")
    ax.hist(ea, bins=bins, alpha=0.7, color="tab:blue", label=f"{labels[1]}: RMS {np.sqrt(np.mean(ea**2)):.3g} mm")
    ax.set_xlabel(f"position error on {what} [mm]")
    ax.set_ylabel("poses")
    ax.legend(fontsize=8)
    return _png(fig)


def _residual_axes(s: ResultSummary, res: np.ndarray) -> tuple[list[str], float, str]:
    """The residual columns' labels, their scale from SI and its unit: x, y, z of points in mm; one column
    per quantity (a joint's torque) in the unit of the kind's error label (the registry's ``error``)."""
    c = s.holdout.comparison or next(iter(s.holdout.blocks), None)
    error = _labels(_kind(c))[0] if c is not None else "position error [mm]"
    unit = error.rsplit("[", 1)[-1].rstrip("]") if "[" in error else "SI"
    if unit != "mm":  # not a length: one column per quantity, in SI
        names = list(s.quantities) if len(s.quantities) == res.shape[1] else [str(i + 1) for i in range(res.shape[1])]
        return names, 1.0, unit
    return (list("xyz") if res.shape[1] >= 3 else ["distance or plane gap"]), 1e3, "mm"  # (N, 3) or (M, 1)


def _residuals(res: np.ndarray, outliers: list[int], used: list[int], axes_of: tuple[list[str], float, str]) -> str:
    labels, scale, unit = axes_of
    fig, axes = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    k = np.arange(len(res))
    for a, label in enumerate(labels):
        axes[0].plot(k, res[:, a] * scale, ".", ms=4, label=label)
    axes[0].set_ylabel(f"residual per {'axis' if unit == 'mm' else 'quantity'} [{unit}]")
    axes[0].legend(fontsize=8, ncol=min(len(labels), 6), loc="upper right")
    norm = np.linalg.norm(res[:, : len(labels)], axis=1) * scale
    axes[1].bar(k, norm, color="tab:gray")
    pos = {p: i for i, p in enumerate(used)}
    flagged = [pos[o] for o in outliers if o in pos]
    if flagged:
        axes[1].bar(flagged, norm[flagged], color="tab:red", label="flagged as outlier")
        axes[1].legend(fontsize=8, loc="upper right")
    axes[1].set_ylabel(f"|residual| [{unit}]")
    axes[1].set_xlabel("fit pose" if unit == "mm" else "fit sample")
    return _png(fig)


def _correlation(names: list[str], C: np.ndarray) -> str:
    n = len(names)
    fig, ax = plt.subplots(figsize=(min(2 + 0.28 * n, 11), min(1.6 + 0.28 * n, 10)))
    im = ax.imshow(C, vmin=-1, vmax=1, cmap="coolwarm")
    ax.set_xticks(range(n), names, rotation=90, fontsize=7)
    ax.set_yticks(range(n), names, fontsize=7)
    fig.colorbar(im, ax=ax, label="correlation")
    return _png(fig)


def _cv(curve: Sequence[CvPoint]) -> str:
    fig, ax = plt.subplots(figsize=(6.5, 3.2))
    c = [r.count for r in curve]
    m = np.array([r.cv_rms_mm for r in curve])
    se = np.array([r.cv_se_mm for r in curve])
    ax.errorbar(c, m, yerr=se, fmt="o-", capsize=3)
    for r in curve:
        if r.chosen:
            ax.plot(
                [r.count],
                [r.cv_rms_mm],
                "s",
                ms=12,
                mfc="none",
                mec="tab:red",
                label="chosen (smallest within 2 paired SE of the best)",
            )
    ax.set_yscale("log")
    ax.set_xlabel("parameters asked for")
    ax.set_ylabel("cross-validated RMS [mm]")
    ax.legend(fontsize=8)
    return _png(fig)


def _trajectory(t: np.ndarray, meas: np.ndarray, before: np.ndarray, after: np.ndarray) -> str:
    fig, axes = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    for a, label in enumerate("xyz"):
        axes[a].plot(t, meas[:, a], color="black", lw=2.5, alpha=0.5, label="measured")
        axes[a].plot(t, before[:, a], ":", color="tab:red", label="before (frames fitted)")
        axes[a].plot(t, after[:, a], "--", color="tab:blue", label="calibrated")
        axes[a].set_ylabel(f"{label} [m]")
    axes[0].legend(fontsize=8)
    axes[3].semilogy(
        t, np.maximum(np.linalg.norm(before - meas, axis=1) * 1e3, 1e-12), ":", color="tab:red", label="before"
    )
    axes[3].semilogy(
        t, np.maximum(np.linalg.norm(after - meas, axis=1) * 1e3, 1e-12), "--", color="tab:blue", label="after"
    )
    axes[3].set_ylabel("|error| [mm]")
    axes[3].set_xlabel("time [s]")
    axes[3].legend(fontsize=8)
    return _png(fig)


def _accuracy(pos: np.ndarray, std: np.ndarray) -> str:
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2))
    s = std * 1e3
    for ax, (i, j) in zip(axes, ((0, 1), (0, 2))):
        sc = ax.scatter(pos[:, i], pos[:, j], c=s, s=6, cmap="viridis")
        ax.set_xlabel(f"{'xyz'[i]} [m]")
        ax.set_ylabel(f"{'xyz'[j]} [m]")
        ax.set_aspect("equal", adjustable="datalim")
    fig.colorbar(sc, ax=list(axes), label="predicted position std [mm]")
    return _png(fig)


FRAMES = "before (frames fitted)"
"""The label of the before model (the frames-only one); a streamed result's is the nominal robot."""


def _labels(kind: str) -> tuple[str, str]:
    """The error a comparison table of a measurement kind shows, and what its rows are (the registry's
    ``error`` and ``row``; a point's for a kind not registered)."""
    mtype = measurement_type(kind) or measurement_type("point")
    assert mtype is not None
    return mtype.error, mtype.row


def _kind(c: ErrorComparison) -> str:
    """The comparison's measurement kind (points when the document names none)."""
    return c.kind or "point"


def _blocks(c: ErrorComparison, blocks: Sequence[ErrorComparison], what: str, before: str = FRAMES) -> list[str]:
    """A comparison per measurement block (``blocks``), or ``c`` when there are none (``before``: its label)."""
    if not blocks:
        return _comparison(c, what, before)
    out = []
    for b in blocks:
        label, rows = _labels(_kind(b))
        out.append(f"<h3>{html.escape(label[: label.index(' [')].capitalize())} ({b.poses} {rows})</h3>")
        out += _comparison(b, what.replace("poses", rows), before)
    return out


def _counts(c: ErrorComparison, blocks: Sequence[ErrorComparison]) -> tuple[str, str]:
    """What a comparison's rows are (``'poses'``, ``'pairs'``, or ``'data'`` for several blocks) and their counts."""
    blocks = blocks or [c]
    rows = [_labels(_kind(b))[1] for b in blocks]
    return (rows[0] if len(rows) == 1 else "data"), ", ".join(f"{b.poses} {r}" for b, r in zip(blocks, rows))


def _comparison(c: ErrorComparison, what: str, before: str = FRAMES) -> list[str]:
    """Tables of a before/after comparison with its intervals (held-out poses or validation data)."""
    rows = [
        [
            label,
            *(f"{x:.4g}" for x in (s.mean, s.rms, s.std, s.max, s.p95)),
            format_interval(s.rms_ci95, ".4g", NO_INTERVAL),
        ]
        for label, s in ((before, c.before), ("after calibration", c.after))
    ]
    head = _labels(_kind(c))[0]
    out = [_table([head, "mean", "RMS", "std", "max", "95th percentile", "RMS 95 % interval"], rows)]
    d = c.difference
    cls = {"better": "ok", "worse": "bad"}.get(c.verdict, "")
    text = VERDICTS.get(c.verdict, c.verdict)
    out.append(
        f"<p>RMS after minus before, paired over the same {c.poses} {html.escape(what)}: "
        f'<b class="{cls}">{d.rms:+.4g} mm</b>'
        + (f", 95 % interval {format_interval(d.ci95, '.4g')} mm" if d.ci95 else "")
        + f': <b class="{cls}">{html.escape(text)}</b>.'
        + (f' <span class="muted">({html.escape(d.method)})</span>' if d.method else "")
        + "</p>"
    )
    return out + (_outliers(c.outliers, c.verdict) if c.outliers is not None else [])


def _outliers(o: Outliers, verdict: str) -> list[str]:
    """The rows of a comparison flagged as outliers, and its figures without them (the verdict stays the one on
    every row)."""
    w, d = o.without, o.without.difference
    text = VERDICTS.get(w.verdict, w.verdict)
    return [
        f'<p class="warn">Outliers: rows {html.escape(str(list(o.rows[:20])))} of the data (error after calibration '
        f"above {o.limit_mm:.3g} mm, the 99.9 % point of the noise) are counted in the figures and the verdict "
        f"above. Without them ({w.poses} poses): RMS {w.before.rms:.4g} mm before, {w.after.rms:.4g} mm after, "
        f"{d.rms:+.4g} mm"
        + (f", 95 % interval {format_interval(d.ci95, '.4g')} mm" if d.ci95 else "")
        + f": <b>{html.escape(text)}</b>"
        + ("." if w.verdict == verdict else "; the verdict on every row, above, is the result's.")
        + "</p>"
    ]


def render_report(bundle: Bundle) -> str:
    """The report of a result bundle, as one self-contained HTML document.

    Everything shown comes from the bundle (:func:`robotcal.workflow._bundle.read_bundle`):
    ``result.json``, ``report_data.npz`` and, when one was made for this result,
    ``validation.json``; a bundle written from Python has the same sections as one written by
    ``robotcal identify``.
    """
    s, arrays = bundle.summary, bundle.arrays
    parts = _overview(s)
    parts += _frame_and_model(s)
    parts += _fit_residuals(s, arrays) if s.holdout.comparison is None else _heldout(s.holdout, arrays)
    v = bundle.validation()
    if v is not None:
        parts += _validation(v)
    parts += _parameters(s)
    parts += _compliance(s.extra.get("compliance"), arrays)
    parts += dynamics_sections(s, arrays, _table, _png, _img)
    parts += _identifiability(s)
    parts += _parameter_choice(s)
    parts += _fit_figures(s, arrays)
    parts.append('<p class="muted" id="render-check">figures not yet checked</p>')
    script = (
        "<script>window.addEventListener('load',function(){var im=Array.prototype.slice.call(document.images);"
        "var ok=im.filter(function(i){return i.complete&&i.naturalWidth>0}).length;"
        "document.getElementById('render-check').textContent='figures rendered: '+ok+'/'+im.length;});</script>"
    )
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f'<meta name="robotcal-result-sha256" content="{bundle.result_id}">'
        f"<title>robotcal report: {html.escape(s.model)}</title><style>{_CSS}</style></head><body>"
        + "\n".join(parts)
        + script
        + "</body></html>\n"
    )


def _validation(v: dict[str, Any]) -> list[str]:
    """The section of a later validation (``validation.json``): its comparison per block, and its warnings."""
    c, blocks = ErrorComparison.from_dict(v), tuple(ErrorComparison.from_dict(b) for b in v.get("blocks") or ())
    parts = [f"<h2>Validation on other data ({_counts(c, blocks)[1]})</h2>"]
    parts.append(f"<p>Data: <code>{html.escape(str(v.get('data')))}</code>.</p>")
    if v.get("frame"):
        f = v["frame"]
        parts.append(
            f"<p>Frame rule of the validation: <b>{html.escape(f['rule'])}</b> "
            f"(<code>--frame {html.escape(f['rule'])}</code>): {html.escape(f['meaning'])}.</p>"
        )
    if v.get("before_model"):  # a streamed result's: the nominal robot
        parts.append(f"<p>Before: {html.escape(str(v['before_model']))}.</p>")
    parts += _blocks(c, blocks, "validation poses", "before (nominal)" if v.get("before_model") else FRAMES)
    return parts + [f'<div class="warn">{html.escape(w)}</div>' for w in v.get("warnings", [])]


def _overview(s: ResultSummary) -> list[str]:
    """Title, outcome, data and fitted quantities, and every warning (the reader's dropped rows too)."""
    status_class = "ok" if s.status == "converged" else "bad"
    read = s.read or {}
    dropped = s.poses.dropped or ()
    sig_txt = describe_noise(s.noise_sigmas or {}, s.exact_quantities)
    if s.noise_sigma_rule:
        sig_txt += f" ({s.noise_sigma_rule})"
    parts = [
        f"<h1>Calibration report: {html.escape(s.model)}</h1>",
        f'<p>Status: <b class="{status_class}">{html.escape(s.status)}</b>: {html.escape(s.message)} '
        f"({html.escape(s.method)}, {html.escape(s.loss)} loss). "
        + (f"Data: <code>{html.escape(str(s.data))}</code>, " if s.data else "Data: given from Python, ")
        + (f"{_read_counts(read)} read ({len(dropped)} dropped), " if "used" in read else "")
        + f"{len(s.poses.used)} fitted, {len(s.poses.held_out)} held out. "
        + (f"Model: <code>{html.escape(str(s.model_source))}</code>." if s.model_source else "")
        + "</p>",
        f"<p>Fitted quantities: <b>{html.escape(' and '.join(s.quantities))}</b>"
        + (f" (noise level {html.escape(sig_txt)})" if sig_txt else "")
        + ".</p>",
    ]
    judged = s.plausibility or {}
    if judged.get("implausible"):  # written anyway (--accept-implausible): say so before anything else
        parts.append(
            '<div class="warn" id="implausible"><b>Implausible result, written anyway (--accept-implausible): '
            "do not use it as a calibration.</b><ul>"
            + "".join(f"<li>{html.escape(str(f))}</li>" for f in judged.get("findings", []))
            + "</ul></div>"
        )
    warnings = list(s.warnings) + [f"row {drop['row']} dropped: {drop['reason']}" for drop in dropped]
    parts.append(
        "<h2>Warnings</h2>" + ("".join(f'<div class="warn">{html.escape(w)}</div>' for w in warnings) or "<p>None.</p>")
    )
    return parts


def _frame_and_model(s: ResultSummary) -> list[str]:
    """The frame rule, the frames-only model against the nominal one, and which model was written and why."""
    rule, written = s.frame, s.model_written
    if not rule and not written:  # result folders written before they were reported
        return []
    parts = ["<h2>Frame rule and model written</h2>"]
    if rule:
        name = html.escape(rule.rule)
        parts.append(
            f"<p>Frame rule: <b>{name}</b> (<code>--frame {name}</code>, "
            f"<code>frame=&quot;{name}&quot;</code>): {html.escape(rule.meaning)}.</p>"
        )
        c = rule.frames_vs_nominal
        if c:
            d = c.difference
            parts.append(
                f"<p>Frames-only model against the nominal one ({html.escape(str(c.nominal))}) on the held-out poses: "
                f"{c.after.rms:.4g} mm against {c.before.rms:.4g} mm RMS, difference "
                f"{d.rms:+.4g} mm {html.escape(format_interval(d.ci95, '+.4g'))}: "
                f"<b>{html.escape(VERDICTS.get(c.verdict, c.verdict))}</b>.</p>"
            )
        check = rule.check
        if check:
            cls = "ok" if check.passed else "bad"
            parts.append(
                f'<p>Check of the known frame: <b class="{cls}">{"passed" if check.passed else "failed"}</b>: '
                f"residuals {check.residual_rms_mm:.4g} mm RMS per axis against a limit of "
                f"{check.limit_mm:.3g} mm ({html.escape(check.limit_basis)}); a registered device frame "
                f"gives {check.registered_rms_mm:.4g} mm.</p>"
            )
    if written:
        fb = "" if written.fallback else " (fallback off)"
        parts.append(f"<p>Model written: <b>{html.escape(written.model)}</b>{fb}: {html.escape(written.reason)}.</p>")
    return parts


def _read_counts(read: Mapping[str, Any]) -> str:
    """What the reader kept: ``'40 poses'``, or per block (``'25 points, 36 plane contacts, 20 distances'``)."""
    names = {"points": "points", "planes": "plane contacts", "distances": "distances"}
    blocks = read.get("blocks") or {}
    if not blocks:
        return f"{read['used']} poses"
    return ", ".join(f"{n} {names.get(k, k)}" for k, n in blocks.items())


def _fit_residuals(s: ResultSummary, arrays: dict[str, np.ndarray]) -> list[str]:
    """With no pose held out: the fit residuals, labelled as the optimistic figures they are."""
    fr = s.fit_residuals
    parts = [f"<h2>Fit residuals (no poses held out, {fr.count if fr else ''} fitted poses)</h2>"]
    parts.append(
        '<p class="muted">No pose was held out, so there is no accuracy figure. These are the residuals of '
        "the poses that were fitted, which are optimistic: the models were made to fit them.</p>"
    )
    if fr:
        parts.append(
            _table(
                ["fit residual [mm]", "mean", "RMS", "std", "max", "95th percentile"],
                [
                    [label, *(f"{x:.4g}" for x in (st.mean, st.rms, st.std, st.max, st.p95))]
                    for label, st in (("before (frames fitted)", fr.before_mm), ("after calibration", fr.after_mm))
                ],
            )
        )
    if "fit_before" in arrays and len(arrays["fit_before"]):
        parts.append(
            _img(
                _histograms(arrays["fit_before"], arrays["fit_after"], "fitted poses (fit residuals)"),
                "Histogram of fit residuals, before and after",
            )
        )
    return parts


def _heldout(h: Holdout, arrays: dict[str, np.ndarray]) -> list[str]:
    """Accuracy on the held-out poses, before and after, with intervals and histograms."""
    assert h.comparison is not None  # the caller shows the fit residuals without one
    what, counts = _counts(h.comparison, h.blocks)
    parts = [f"<h2>Accuracy on held-out {what} ({html.escape(h.method)}, {counts})</h2>"]
    parts.append(
        '<p class="muted">"Before" is the nominal kinematics with the base and tool frames fitted, so the '
        "improvement shown is the calibration's, not the frames'. Intervals: 95 % confidence, paired over "
        "the held-out poses (the method is named beside the difference).</p>"
    )
    parts += _blocks(h.comparison, h.blocks, "held-out poses")
    if "heldout_before" in arrays and len(arrays["heldout_before"]) and _kind(h.comparison) == "point":
        parts.append(  # the arrays hold the first block's errors: points' positions, the histogram's x axis
            _img(
                _histograms(arrays["heldout_before"], arrays["heldout_after"]),
                "Histogram of held-out position errors, before and after",
            )
        )
    return parts


def _parameters(s: ResultSummary) -> list[str]:
    """The identified parameters against the nominal ones, in mm and deg, with standard errors."""
    rows = []
    for p in s.parameters:
        nom, unit = _fmt(p.nominal, p.unit)
        ident, _ = _fmt(p.identified, p.unit)
        change, _ = _fmt(p.identified - p.nominal, p.unit)
        std, _ = _fmt(p.std, p.unit)
        name = p.name + (f" (stands for {p.stands_for}; std of the combination)" if p.stands_for else "")
        rows.append([name, unit, nom, ident, change, std])
    prior = s.prior or {}
    weak = set(prior.get("weakly_determined", []))
    note = (
        f" Prior: {prior['summary']}; weakly determined (the prior more than the data): {', '.join(sorted(weak))}."
        if prior.get("summary") and weak
        else (f" Prior: {prior['summary']}." if prior.get("summary") else "")
    )
    for f in s.extra.get("model_families") or []:  # an added family's settings (the drift's reference)
        note += f" Family {f['family']}: " + ", ".join(
            f"{k} {v}" for k, v in f.items() if k not in ("family", "values")
        )
    return [
        "<h2>Identified parameters</h2>",
        '<p class="muted">Base and tool entries are corrections to the registered device frame and tool point; '
        "standard errors are the posterior ones (the residual noise level and the prior)." + html.escape(note) + "</p>",
        _table(["parameter", "unit", "nominal", "identified", "change", "std"], rows, left=2),
    ]


def _identifiability(s: ResultSummary) -> list[str]:
    """Rank, condition number, observability; what was held and what absorbs it; correlations."""
    ident = s.identifiability
    obs = ident.get("observability", {})
    parts = ["<h2>Identifiability</h2>"]
    cond = ident.get("condition_number")
    parts.append(
        _table(
            ["rank", "parameters asked", "condition number", "O1", "O2", "O3", "O4", "O5"],
            [
                [
                    ident["rank"],
                    len(ident["parameters"]),
                    "inf" if cond is None else f"{cond:.4g}",
                    *(f"{obs.get(k, 0):.4g}" for k in ("O1", "O2", "O3", "O4", "O5")),
                ]
            ],
            left=0,
        )
    )
    if s.unidentifiable:
        parts.append(
            f"<p>Held at nominal (not identifiable from these data): <code>{html.escape(', '.join(s.unidentifiable))}</code></p>"
        )
        combos = ident.get("combinations", {})
        if combos:
            parts.append(
                _table(
                    ["base parameter", "also absorbs"],
                    [[b, " ".join(f"{c:+.4g} {j}" for j, c in cm.items())] for b, cm in combos.items()],
                )
            )
    if s.high_correlations:
        parts.append(
            _table(
                ["parameter", "parameter", "correlation"],
                [[c.a, c.b, f"{c.correlation:+.4f}"] for c in s.high_correlations],
                left=2,
            )
        )
    if s.correlation:
        parts.append(
            _img(
                _correlation([p.name for p in s.parameters], np.array(s.correlation)),
                "Correlation matrix of the identified parameters",
            )
        )
    return parts


def _parameter_choice(s: ResultSummary) -> list[str]:
    """The cross-validation curve of ``parameters="auto"`` (nothing when the parameters were given)."""
    if not s.cv_curve:
        return []
    return [
        "<h2>Parameter choice (cross-validation)</h2>",
        _img(_cv(s.cv_curve), "Cross-validated RMS error against the number of parameters"),
        _table(
            ["parameters", "CV RMS [mm]", "standard error [mm]", "chosen", "folds"],
            [
                [r.count, f"{r.cv_rms_mm:.4g}", f"{r.cv_se_mm:.3g}", "yes" if r.chosen else "", r.method]
                for r in s.cv_curve
            ],
            left=0,
        ),
    ]


def _fit_figures(s: ResultSummary, arrays: dict[str, np.ndarray]) -> list[str]:
    """Residuals per pose, the trajectory plots, the accuracy map and the registered device frame."""
    parts = ["<h2>Residuals of the fit</h2>"]
    res = np.array(s.residuals_m)
    outliers = list(s.poses.outliers)
    if res.size:
        axes = _residual_axes(s, res)
        what = "per fit pose and per axis" if axes[2] == "mm" else "per fit sample and per quantity"
        parts.append(_img(_residuals(res, outliers, list(s.poses.used), axes), f"Residuals {what}"))
    if outliers:
        parts.append(f"<p>Poses flagged as outliers (indices in the file): {outliers}</p>")
    if "time" in arrays:
        parts.append("<h2>Trajectory</h2>")
        parts.append(
            _img(
                _trajectory(arrays["time"], arrays["traj_measured"], arrays["traj_before"], arrays["traj_after"]),
                "x, y, z against time: measured, before and after calibration, and the position error",
            )
        )
    if "accuracy_position" in arrays:
        parts += _accuracy_section(s.accuracy_map, arrays)
    return parts + _device_frame(s)


def _accuracy_section(am: AccuracySummary | None, arrays: dict[str, np.ndarray]) -> list[str]:
    """The task-space accuracy map: its summary and the figure."""
    figures = (
        f"median {am.median_mm:.3g} mm, 95th percentile {am.p95_mm:.3g} mm, max {am.max_mm:.3g} mm"
        if am
        else "median 0 mm, 95th percentile 0 mm, max 0 mm"
    )
    return [
        "<h2>Task-space accuracy map</h2>",
        f"<p>Predicted position standard deviation of the calibrated model over {am.samples if am else ''} random "
        f"configurations: {figures}.</p>",
        _img(
            _accuracy(arrays["accuracy_position"], arrays["accuracy_std"]),
            "Predicted position uncertainty over the workspace",
        ),
    ]


def _compliance(c: Mapping[str, Any] | None, arrays: dict[str, np.ndarray]) -> list[str]:
    """Joint compliance: what it assumed (payload, stiffnesses), the deflection it predicts over the
    workspace, and what is left on the held-out poses when it is ignored."""
    if not c or "compliance_deflection" not in arrays:
        return []
    load = c.get("payload")
    said = "no payload" if not load else f"a payload of {load['mass_kg']:g} kg at {load['com_m']} m (tool frame)"
    stiff = ", ".join(f"{k} {v:.3g}" if v is not None else f"{k} rigid" for k, v in c.get("stiffness", {}).items())
    parts = [
        "<h2>Joint compliance</h2>",
        f"<p>Deflection c<sub>i</sub> &tau;<sub>i</sub>(q) under gravity and {html.escape(said)}, &tau; from the "
        f"model's inertials at the link side. Stiffnesses 1/c<sub>i</sub> (N m/rad, N/m): {html.escape(stiff)}.</p>",
    ]
    ign, aft = c.get("heldout_ignored_mm"), c.get("heldout_after_mm")
    if ign and aft:
        parts.append(
            f"<p>On the held-out poses: RMS {aft['rms']:.3g} mm with the compliance, {ign['rms']:.3g} mm when it "
            f"is ignored (the same model with every c<sub>i</sub> = 0; max {aft['max']:.3g} mm against "
            f"{ign['max']:.3g} mm).</p>"
        )
        ignored = _histograms(
            arrays["heldout_rigid"],
            arrays["heldout_after"],
            "held-out poses",
            ("compliance ignored", "with compliance"),
        )
        parts.append(_img(ignored, "Held-out position errors: compliance ignored and modelled"))
    fig = deflection_figure(arrays["compliance_position"], arrays["compliance_deflection"])
    parts.append(_img(_png(fig), "Predicted tool deflection under gravity and payload over the workspace"))
    return parts


def _device_frame(s: ResultSummary) -> list[str]:
    """The registered device frame and where the fit left it (points only: distances and contacts register none)."""
    reg = s.registration
    if not reg or "position" not in s.quantities:
        return []
    parts = ["<h2>Device frame</h2>"]
    if not reg.registered:
        known = s.frame is not None and s.frame.rule == "known"
        return parts + [
            "<p>Not registered: "
            + (
                "the data are in the robot's base frame (frame rule <b>known</b>); base_* held at nominal.</p>"
                if known
                else "the fit started from the nominal frames (no closed-form registration).</p>"
            )
        ]
    parts.append(
        f"<p>Registered in closed form: base at {np.round(reg.base_xyz_m, 4).tolist()} m, "
        f"rpy {np.round(reg.base_rpy_deg, 3).tolist()} deg; tool point {np.round(reg.tool_point_m, 5).tolist()} m "
        f"(registration RMS {reg.rms_mm:.3g} mm before the fit).</p>"
    )
    frame = s.device_frame  # result folders written before it was reported have none
    if frame:
        names = lambda ns: html.escape(", ".join(str(n) for n in ns))  # noqa: E731
        held = f"; held at the registration's: {names(frame.held)}" if frame.held else ""
        parts.append(
            f"<p>After the fit: base at {np.round(frame.xyz_m, 5).tolist()} m, rpy "
            f"{np.round(frame.rpy_deg, 4).tolist()} deg (fitted: {names(frame.fitted) or 'none'}{held}).</p>"
        )
    return parts


def write_report(result_dir: str | Path) -> Path:
    """Write ``result_dir/report.html`` from the result bundle there (or the streamed result,
    :func:`robotcal.report._streamed.render_streamed`).

    Raises
    ------
    DataError
        If the folder does not hold one complete result (see :func:`robotcal.workflow.read_result`).
    robotcal.io._files.OutputError
        If the report cannot be written, or another run is writing the folder.
    """
    d = Path(result_dir)
    read_result(d).validation()  # a folder that is no result is refused before a lock is taken
    check_derived_file(d, "report.html")
    with folder_lock(d):
        bundle = read_result(d)  # again, under the lock
        check_derived_file(d, "report.html")
        try:
            if isinstance(bundle, StreamedResult):
                doc = render_streamed(bundle, _table, _fmt, _validation, _CSS)
            else:
                doc = render_report(bundle)
        except (KeyError, TypeError, ValueError, IndexError, AttributeError) as e:
            raise DataError(
                f"{d / 'result.json'}: a field the report shows is malformed ({type(e).__name__}: "
                f"{' '.join(str(e).split())[:120]})"
            ) from None
        return write_text_atomic(d / "report.html", doc)

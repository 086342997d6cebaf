"""The report of a streamed result (``robotcal identify --chunk-poses``): what its folder holds, and what not.

A streamed folder holds ``result.json`` and ``calibrated.yaml`` (:class:`robotcal.workflow.StreamedResult`):
the report shows the outcome and every warning, the streaming (chunk, passes, poses), the reader's
counts and dropped rows, the parameters with their standard errors, the fit residuals (labelled as
the optimistic figure they are), a later validation when one was made for this result, and the list
of what a streamed fit does not compute (:data:`robotcal.workflow.NOT_COMPUTED`) in place of the
sections it has no data for.
"""

from __future__ import annotations

import html
from collections.abc import Callable
from typing import Any

from robotcal.workflow import NOT_COMPUTED, StreamedResult


def render_streamed(
    r: StreamedResult,
    table: Callable[..., str],
    fmt: Callable[[float, str], tuple[str, str]],
    validation: Callable[[dict[str, Any]], list[str]],
    css: str,
) -> str:
    """The report of a streamed result, as one self-contained HTML document (``table``, ``fmt``,
    ``validation`` and ``css``: the full report's helpers, :mod:`robotcal.report._html`)."""
    d = r.document
    s, read = d.get("streamed") or {}, d.get("read") or {}
    status_class = "ok" if d.get("status") == "converged" else "bad"
    dropped = read.get("dropped") or []
    parts = [
        f"<h1>Calibration report: {html.escape(str(d.get('model')))} (streamed fit)</h1>",
        f'<p>Status: <b class="{status_class}">{html.escape(str(d.get("status")))}</b>: '
        f"{html.escape(str(d.get('message')))} ({html.escape(str(d.get('method')))}, {html.escape(str(d.get('loss')))} "
        f"loss). Data: <code>{html.escape(str(d.get('data')))}</code>, {read.get('rows', '?')} rows read, "
        f"{s.get('poses', '?')} poses fitted ({len(dropped)} dropped), {s.get('chunk_poses', '?')} poses a chunk, "
        f"{s.get('passes', '?')} passes over the data. Model: <code>{html.escape(str(d.get('model_source')))}</code>."
        "</p>",
    ]
    warnings = [*map(str, d.get("warnings", [])), *(f"row {x['row']} dropped: {x['reason']}" for x in dropped)]
    parts.append("<h2>Warnings</h2>" + "".join(f'<div class="warn">{html.escape(w)}</div>' for w in warnings))
    parts.append(
        "<h2>What a streamed fit does not compute</h2><p>The folder holds result.json and calibrated.yaml "
        "only; identify's full result (without <code>--chunk-poses</code>) holds these too:</p><ul>"
        + "".join(f"<li>{html.escape(x)}</li>" for x in NOT_COMPUTED)
        + "</ul>"
    )
    fr = d.get("fit_residuals") or {}
    parts.append(
        f"<h2>Fit residuals ({fr.get('count', '?')} fitted poses)</h2><p>RMS {float(fr.get('rms_mm', 0.0)):.4g} mm, "
        f"noise level {float(d.get('noise_sigma_m', 0.0)) * 1e3:.4g} mm. These are the residuals of the poses "
        "that were fitted, an optimistic figure: no pose was held out.</p>"
    )
    v = r.validation()
    if v is not None:
        parts += validation(v)
    parts += _parameters(d, table, fmt)
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f'<meta name="robotcal-result-sha256" content="{r.result_id}">'
        f"<title>robotcal report: {html.escape(str(d.get('model')))}</title><style>{css}</style></head><body>"
        + "\n".join(parts)
        + "</body></html>\n"
    )


def _parameters(d: Any, table: Callable[..., str], fmt: Callable[[float, str], tuple[str, str]]) -> list[str]:
    """The identified parameters against the nominal ones, in mm and deg, with standard errors."""
    rows = []
    for p in d["parameters"]:
        nom, unit = fmt(p["nominal"], p["unit"])
        rows.append(
            [
                p["name"],
                unit,
                nom,
                *(fmt(v, p["unit"])[0] for v in (p["identified"], p["identified"] - p["nominal"], p["std"])),
            ]
        )
    held = ", ".join(map(str, d.get("unidentifiable") or [])) or "none"
    return [
        "<h2>Identified parameters</h2>",
        '<p class="muted">Tool entries are corrections to the tool point, in the robot\'s base frame (base_* held '
        "at nominal); standard errors from the fit's residual noise level, no prior. Held at nominal (not "
        f"determined by these poses): {html.escape(held)}.</p>",
        table(["parameter", "unit", "nominal", "identified", "change", "std"], rows, left=2),
    ]

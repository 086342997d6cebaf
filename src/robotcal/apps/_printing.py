"""The command line's printing: its words for the library's parameters, its tables and its summaries.

Library messages name Python parameters (``holdout=``); :func:`cli_message` shows the options
(``--holdout``) through the one table :data:`PARAMETER_FLAGS`. Tables print whole figures
(:func:`print_figures`). Rich is imported inside the functions, so that ``robotcal --help``
stays light.
"""

from __future__ import annotations

import json
import re
from collections.abc import Sequence
from typing import TYPE_CHECKING

from robotcal.core import from_si, table_units

if TYPE_CHECKING:  # imported where used, so that `robotcal --help` stays light (bench/startup_bench.py)
    import argparse

    from rich.console import Console, JustifyMethod


PARAMETER_FLAGS = {
    "base_link": "--base-link",
    "tip_link": "--tip-link",
    "tip_site": "--tip-site",
    "repair_inertia": "--repair-inertia",
    "parameters": "--params",
    "holdout": "--holdout",
    "folds": "--folds",
    "method": "--method",
    "loss": "--loss",
    "length_unit": "--length-unit",
    "angle_unit": "--angle-unit",
    "max_position": "--max-position",
    "joint_limits": "--joint-limits",
    "drop_invalid": "--drop-invalid",
    "noise_mm": "--noise-mm",
    "duration": "--duration",
    "sample_dt": "--sample-dt",
    "settle_time": "--settle-time",
    "kp": "--kp",
    "bandwidth": "--servo-bandwidth",
    "gravity_compensation": "--gravity-compensation",
    "prior": "--prior",
    "param_scales": "--param-scales",
    "frame": "--frame",
    "fallback": "--no-fallback",
    "accept_implausible": "--accept-implausible",
    "joints": "--joints",
    "force": "--force",
    "drift": "--drift",
    "kinds": "--kind",
    "truth": "--truth",
    # torque logs (apps/_logoptions.py)
    "sample_time": "--sample-time",
    "time_tolerance": "--time-tolerance",
    "time_unit": "--time-unit",
    "log_angle_unit": "--log-angle-unit",
    "exclude": "--exclude",
    "gains": "--gains",
    "ratios": "--ratios",
    "coupling": "--coupling",
    "signs": "--signs",
    "offsets": "--offsets",
    "cutoff": "--cutoff",
    "decimate": "--decimate",
    "trim": "--trim",
    "rest_velocity": "--rest-velocity",
    "dead_band": "--dead-band",
    "payload": "--payload",
    "stiffness": "--stiffness",
    "poses": "--poses",
    "trials": "--trials",
    "noise": "--noise-mm",
    "tolerances": "--tolerances",
    "workers": "--workers",
    "scheduler": "--scheduler",
    "timeout": "--timeout",
    "chunk": "--chunk",
    "heldout": "--heldout",
    "candidates": "--candidates",
    "max_evaluations": "--evaluations",
    "starts": "--starts",
}
"""The library parameters that a command-line option sets, and that option: library errors name
the parameter (``holdout=``), and :func:`cli_message` shows the option (``--holdout``) instead."""


_PARAMETER_RX = re.compile(r"\b(" + "|".join(PARAMETER_FLAGS) + r")=(True\b|False\b|'[\w.+-]*'|\"[\w.+-]*\")?")


def cli_message(message: str) -> str:
    """A library message with the command line's words: ``holdout=`` becomes ``--holdout``.

    Only the keyword form is a parameter (a link named ``base_link`` stays). A value follows the
    option: ``length_unit='mm'`` becomes ``--length-unit mm``; ``repair_inertia=True`` a bare switch,
    and so does ``fallback=False`` (``--no-fallback``).
    """

    def flag(m: re.Match[str]) -> str:
        option, value = PARAMETER_FLAGS[m.group(1)], m.group(2)
        if value == "True" or (value == "False" and option.startswith("--no-")):
            return option
        if value == "False":  # no switch says it: the value stays, as it was
            return f"{option} False"
        if value:
            return f"{option} {value[1:-1]}"
        glued = m.end() == len(m.string) or m.string[m.end()] in " ,;)"
        return option if glued else option + " "

    return _PARAMETER_RX.sub(flag, message)


def figure(value: float) -> str:
    """A figure of a table: 4 significant digits, 3 in exponent form (``4.83e-13``), so a column stays narrow."""
    text = f"{value:.4g}"
    return f"{value:.3g}" if "e" in text else text


def print_figures(
    out: Console,
    title: str,
    header: Sequence[str],
    rows: Sequence[Sequence[str]],
    caption: str | None = None,
    justify: JustifyMethod = "right",
) -> None:
    """Print a table that never cuts a figure: each column is at least as wide as its longest word
    (a number, a unit, an interval's bound), and folds rather than cuts what is wider still.

    Rich shrinks the columns to the console's width by cutting their cells with an ellipsis
    (``2.286e-…``); here the cells wrap between words instead, and every number stays whole. A
    table wider than the console even so is printed whole (not cropped): the terminal wraps it.
    """
    from rich.table import Table

    t = Table(title=title, caption=caption)
    for i, name in enumerate(header):
        longest = max((len(w) for r in rows for w in str(r[i]).split()), default=1)
        t.add_column(name, justify=justify, overflow="fold", min_width=longest)
    for r in rows:
        t.add_row(*r)
    out.print(t, crop=False)


def _warn(out: Console, text: str) -> None:
    """Print a warning of the library in the command line's words (``--params``, not ``parameters=``)."""
    from rich.markup import escape

    out.print(f"[yellow]warning:[/yellow] {escape(cli_message(text))}", highlight=False)


def _print_demo(s: dict, files: list[str], out: Console) -> None:

    out.print(f"[bold]robotcal demo[/bold]: {s['model']}, noise {s['noise_mm']:g} mm per axis, seed {s['seed']}")
    m = s["measurement"]
    out.print(
        f"Measurement: MuJoCo {m['mujoco_version']}, {m['duration_s']:g} s at {m['timestep_s'] * 1e3:g} ms steps, "
        f"{m['samples']} samples; servo tracking error up to {m['tracking_error_max_mrad']:.1f} mrad "
        "(joint angles recorded from the simulator state)"
    )
    rows: list[tuple[str, ...]] = []
    for p in s["parameters"]:
        # lengths in m and mm, angles in deg and mdeg, gains in % and ppm: the units a user reads
        u, (u1, u2) = p["unit"], table_units(p["unit"])
        rows.append(
            (
                p["name"],
                f"{from_si(p['initial'], u, u1):.4f} {u1}",
                f"{from_si(p['identified'], u, u1):.6f} {u1}",
                f"{from_si(p['std'], u, u2):.3g} {u2}",
                f"{from_si(p['truth'], u, u1):.4f} {u1}",
                f"{from_si(p['error'], u, u2):+.3g} {u2}",
            )
        )
    title = (
        f"Identification: {s['status']} in {s['iterations']} iterations, "
        f"{s['poses']['count']} poses, condition number {s['condition_number']:.3g}"
    )
    print_figures(out, title, ("parameter", "initial", "identified", "std", "as-built", "error"), rows)
    rows = []  # the validation table
    for key, label in (("paper", "paper (fit poses from it)"), ("heldout", "held-out")):
        r = s["validation"]["trajectories"][key]
        keys = ("rms_before_mm", "rms_after_mm", "max_before_mm", "max_after_mm", "predicted_model_rms_mm")
        rows.append((label, *(figure(r[k]) for k in keys)))
    title = "Validation: tool position error, nominal model (before) vs identified (after)"
    print_figures(
        out, title, ("trajectory", "RMS before", "RMS after", "max before", "max after", "predicted* after"), rows
    )
    out.print("All figures in mm. *RMS error expected from the parameters' standard errors alone.")
    for w in s["warnings"]:
        _warn(out, w)
    if s["noise_mm"] > 0:
        out.print(
            f"Noise floor of the after-figures: RMS {s['validation']['noise_floor_rms_mm']:.3g} mm "
            "(measurement noise alone, for a perfect model)"
        )
    if s.get("pose_design"):
        _print_pose_design(s["pose_design"], out)
    out.print("Wrote " + ", ".join(files))


def _print_pose_design(pdz: dict, out: Console) -> None:
    rows = []
    for key, label in (("paper_poses", "paper (sine)"), ("designed_poses", "designed")):
        r = pdz[key]
        err = "-" if r["param_rms_error_mm"] is None else f"{r['param_rms_error_mm']:.3g}"
        rows.append((label, err, f"{r['holdout_rms_mm']:.3g}", f"{r['condition_number']:.3g}", f"{r['O1']:.3g}"))
    title = (
        f"Pose design: the paper's {pdz['paper_poses']['poses']} sine poses against "
        f"{pdz['designed_poses']['poses']} designed poses (O1, DETMAX), {pdz['noise_mm']:g} mm noise"
    )
    print_figures(out, title, ("poses", "param RMS error [mm]", "held-out RMS [mm]", "condition number", "O1"), rows)


def _print_simulated(
    args: argparse.Namespace, blocks: list, model, meta: dict, warnings: list[str], out: Console
) -> None:

    from robotcal.io import columns_of

    counts = {columns_of(b).block: len(b) for b in blocks}
    if args.json:
        servo = next((b.meta.get("servo") for b in blocks if "servo" in b.meta), None)
        summary = {"out": str(args.out), "poses": len(blocks[0]), "blocks": counts, **meta, "servo": servo}
        print(json.dumps({**summary, "warnings": warnings}, indent=2))
    elif not args.quiet:
        for w in warnings:
            _warn(out, w)
        what = {"points": "poses", "planes": "plane contacts", "distances": "distances"}
        listing = " and ".join(f"{n} {what[k]}" for k, n in counts.items())
        out.print(
            f"Wrote {listing} of {model.name}"
            + (
                f" ({' and '.join(m for m in meta['measured'] if m in ('position', 'orientation'))})"
                if "points" in counts
                else ""
            )
            + f" to {args.out}"
            + (f"; truth in {args.truth}" if args.truth else "")
        )


def _print_dropped(report, out: Console) -> None:
    from rich.markup import escape

    for d in report.dropped:
        out.print(f"[yellow]dropped[/yellow] row {d['row']}: {escape(cli_message(d['reason']))}", highlight=False)


BEFORE_AFTER = "before: the nominal robot with its frames fitted; after: the calibrated robot"
"""The caption of every before/after table (its rows say only "before" and "after", to keep it narrow)."""


_ROW_WORDS = {"point": "poses", "pose": "poses", "distance": "pairs", "plane": "contacts"}


def _print_comparison(c: dict, title: str, out: Console, caption: str = BEFORE_AFTER) -> None:
    from robotcal.validation import NO_INTERVAL, VERDICTS, format_interval

    rows = []
    for label, key in (("before", "before_mm"), ("after", "after_mm")):
        v = c[key]
        rms = (figure(v["mean"]), figure(v["rms"]), format_interval(v.get("rms_ci95"), empty=NO_INTERVAL))
        rows.append((label, *rms, *(figure(v[k]) for k in ("std", "max", "p95"))))
    header = ("", "mean", "RMS", "RMS 95 % interval", "std", "max", "p95")
    print_figures(out, title, header, rows, caption)
    d = c["difference_mm"]
    out.print(
        f"RMS after minus before: {d['rms']:+.4g} mm"
        + ("" if d["ci95"] is None else f", 95 % interval [{d['ci95'][0]:+.4g}, {d['ci95'][1]:+.4g}] mm")
        + f" (paired over the same {c['poses']} {_ROW_WORDS.get(c.get('kind', 'point'), 'poses')}): {VERDICTS.get(c['verdict'], c['verdict'])}",
        highlight=False,
    )
    if c.get("outliers"):  # the same figures without the rows no noise explains; the verdict above stays
        out.print(outlier_line(c["outliers"], c["verdict"]), highlight=False)


def outlier_line(o: dict, verdict: str) -> str:
    """The console's line on a comparison's outliers: which rows, and the figures without them."""
    from robotcal.validation import VERDICTS, format_interval

    w = o["without"]
    b, a, d = w["before_mm"]["rms"], w["after_mm"]["rms"], w["difference_mm"]
    ci = "" if d["ci95"] is None else f", 95 % interval {format_interval(d['ci95'], '+.4g')} mm"
    return (
        f"Without the {len(o['rows'])} outlier row(s) {o['rows'][:20]} (error after above {o['limit_mm']:.3g} mm): "
        f"RMS {b:.4g} mm before, {a:.4g} mm after, {d['rms']:+.4g} mm{ci}: {VERDICTS.get(w['verdict'], w['verdict'])}"
        + ("" if w["verdict"] == verdict else "; the verdict on every row, above, is the result's")
    )


BLOCK_ERRORS = {
    "point": ("Position error", "poses"),
    "pose": ("Position error", "poses"),
    "distance": ("Distance error", "pairs"),
    "plane": ("Distance from the fitted plane", "contacts"),
}
"""What the statistics of each kind of block measure, and what its rows are."""


BLOCK_ROWS = {"points": "points", "planes": "plane contacts", "distances": "distances"}
"""The rows of each block of a file (ReadReport.blocks)."""


def _block_title(c: dict, which: str) -> str:
    """``Distance error on 12 held-out pairs``: the title of one block's comparison."""
    what, rows = BLOCK_ERRORS.get(c.get("kind", "point"), ("Error", "rows"))
    return f"{what} on {c['poses']} {which} {rows}"


def compliance_line(c: dict) -> str:
    """The console's line on a calibration with joint compliance (``result.json``'s ``compliance``)."""
    load = c.get("payload")
    said = f"payload {load['mass_kg']:g} kg at {load['com_m']} m (tool frame)" if load else "no payload"
    line = f"Compliance: deflection under gravity ({c['gravity_m_s2']} m/s^2, robot base frame) and {said}"
    d, ign, aft = c.get("deflection_mm"), c.get("heldout_ignored_mm"), c.get("heldout_after_mm")
    if d:
        line += f"; predicted tool deflection median {d['median']:.3g} mm, max {d['max']:.3g} mm over the workspace"
    if ign and aft:
        line += f"; held-out RMS {aft['rms']:.3g} mm with it, {ign['rms']:.3g} mm ignored"
    return line


def _print_identify(s: dict, out: Console) -> None:
    from rich.markup import escape

    from robotcal.validation import describe_noise

    h = s["holdout"]
    sig = describe_noise(s["noise_sigmas"], s.get("exact_quantities") or {})
    read = s.get("read") or {}
    out.print(
        f"[bold]{s['model']}[/bold]: {s['status']} in {s['iterations']} iterations; {len(s['parameters'])} parameters "
        f"identified ({s['parameters_asked']}), {len(s['unidentifiable'])} held at nominal; "
        + (
            f"{read['rows']} rows read, " * ("rows" in read)
            + f"{read.get('used', len(s['poses']['used']) + len(s['poses']['held_out']))} poses used, "
            if not read.get("blocks")
            else f"{', '.join(f'{n} {BLOCK_ROWS[k]}' for k, n in read['blocks'].items())} read, "
        )
        + f"{len(s['poses']['dropped'])} dropped"
        + (
            f", {len(read['missing_markers'])} marker readings missing (empty cells)"
            if read.get("missing_markers")
            else ""
        )
    )
    out.print(f"Fitted: {' and '.join(s['quantities'])} (noise level {sig})", highlight=False)
    if s.get("noise_sigma_rule"):
        out.print(f"Noise level under the robust loss: {escape(s['noise_sigma_rule'])}", highlight=False)
    if s.get("prior"):
        out.print(f"Prior: {escape(s['prior'].get('summary', s['prior']['rule']))}", highlight=False)
    for f in s.get("model_families") or []:  # an added family's settings (the drift's reference)
        settings = ", ".join(f"{k} {v}" for k, v in f.items() if k not in ("family", "values"))
        out.print(f"Family {escape(f['family'])}: {escape(settings or 'no settings')}", highlight=False)
    if h["method"] == "none":
        f = s["fit_residuals"]
        title = f"Fit residuals of the {f['count']} fitted poses (no poses held out: not an accuracy figure), mm"
        keys = ("mean", "rms", "std", "max", "p95")
        rows = [
            (label, *(figure(f[key][k]) for k in keys))
            for label, key in (("before", "before_mm"), ("after", "after_mm"))
        ]
        print_figures(out, title, ("", "mean", "RMS", "std", "max", "p95"), rows, BEFORE_AFTER)
    else:
        for b in h.get("blocks") or [h]:  # one table per block of a mixed set
            _print_comparison(b, f"{_block_title(b, 'held-out')} ({h['method']}), mm", out)
    _print_frame(s, out)
    if s.get("compliance"):
        out.print(compliance_line(s["compliance"]), highlight=False)
    for w in s["warnings"][len(s.get("model_warnings") or []) :]:  # the robot reader's were printed as it read
        _warn(out, w)


def _print_frame(s: dict, out: Console) -> None:
    """The frame rule, the frames-only model against the nominal one, and which model was written (and why)."""
    from rich.markup import escape

    from robotcal.validation import VERDICTS, format_interval

    rule = s.get("frame") or {"rule": "fit"}
    out.print(f"Frame: --frame {rule['rule']} ({escape(cli_message(rule.get('meaning', '')))})", highlight=False)
    c = rule.get("frames_vs_nominal")
    if c:
        d = c["difference_mm"]
        out.print(
            f"Frames-only against the nominal model ({c['nominal']}) on the held-out poses: "
            f"{c['after_mm']['rms']:.4g} mm against {c['before_mm']['rms']:.4g} mm RMS, difference {d['rms']:+.4g} mm"
            + ("" if d["ci95"] is None else f", 95 % interval {format_interval(d['ci95'], '+.4g')} mm")
            + f": {VERDICTS.get(c['verdict'], c['verdict'])}",
            highlight=False,
        )
    w = s.get("model_written") or {}
    if w:
        hint = "; pass --no-fallback to write the calibrated model anyway" if w["model"] == "frames-only" else ""
        out.print(f"Model written: {w['model']}: {escape(cli_message(w['reason']))}{hint}", highlight=False)

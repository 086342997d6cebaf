"""Command-line options that read a torque log CSV and filter it: for the commands that take one.

:func:`log_options` adds them to a parser, :func:`read_log` turns them into a filtered
:class:`robotcal.measure.TorqueLog` (:func:`robotcal.io.read_torque_log`, then
:func:`robotcal.measure.filter_log`), so that a real arm's log is read with options alone. The
library is imported inside the functions, so that ``robotcal --help`` stays light.
"""

from __future__ import annotations

import argparse
from typing import Any

from robotcal.apps._torquesim import drive_options
from robotcal.core import DataError

DEFAULT_CUTOFF = 10.0
"""``--cutoff``, Hz: above an excitation's highest harmonic (robotcal excite prints it), below the noise."""


def log_options(p: argparse.ArgumentParser) -> None:
    """The torque-log options: what the columns hold, the drive, the sampling and the filter."""
    g = p.add_argument_group("torque log (CSV: time, q_<joint>, tau_<joint> or current_<joint>)")
    g.add_argument(
        "--effort", default="torque", choices=["torque", "current"], help="what the efforts are (default: torque)"
    )
    g.add_argument(
        "--effort-data", metavar="FILE", help="efforts in a file of their own, with the same time column (or rows)"
    )
    g.add_argument(
        "--time-column",
        metavar="NAME",
        help="name of the time column (default: time); 'none': the log has none, its rows are at --sample-time",
    )
    g.add_argument("--position-columns", metavar="C[,...]", help="names of the position columns, one per joint")
    g.add_argument("--effort-columns", metavar="C[,...]", help="names of the effort columns, one per joint")
    g.add_argument(
        "--sample-time", type=float, metavar="S", help="nominal sample time, s: check the time column against it"
    )
    g.add_argument(
        "--time-tolerance", type=float, metavar="S", help="largest timestamp jitter, s (default: half a sample)"
    )
    g.add_argument("--time-unit", default="s", choices=["s", "ms", "us"], help="unit of the time column (default: s)")
    g.add_argument(
        "--log-angle-unit", choices=["rad", "deg"], help="angles of the log (default: its '# units:' line, else rad)"
    )
    g.add_argument(
        "--ratios", metavar="R[,...]", help="motor-side positions: reduction ratios, motor turns per joint turn"
    )
    g.add_argument(
        "--coupling", metavar="M,J=C[;...]", help="motor M (1-based) also turns C times joint J, e.g. 6,5=0.5"
    )
    g.add_argument("--gains", metavar="K[,...]", help="drive gains of currents, N m per A at the motor")
    g.add_argument("--signs", metavar="S[,...]", help="+1 or -1 per logged effort (sign flips)")
    g.add_argument("--offsets", metavar="DEG[,...]", help="the log's reading of each joint at the model's zero, deg")
    g.add_argument("--exclude", metavar="JOINT[,...]", help="joints whose efforts were not logged (all-zero columns)")
    f = p.add_argument_group("filter (zero-phase Butterworth of positions and torques, central differences)")
    f.add_argument(
        "--cutoff", type=float, default=DEFAULT_CUTOFF, metavar="HZ", help="cut-off, Hz (default: %(default)g)"
    )
    f.add_argument("--filter-order", type=int, default=4, metavar="K", help="Butterworth order (default: 4)")
    f.add_argument("--decimate", type=int, default=1, metavar="K", help="keep every K-th sample (default: 1)")
    f.add_argument("--trim", type=float, metavar="S", help="s cut from both ends (default: 3 / cutoff)")
    f.add_argument("--rest-velocity", type=float, metavar="RAD_S", help="trim the rest at both ends: slower than this")
    f.add_argument(
        "--dead-band",
        type=float,
        default=None,
        metavar="RAD_S",
        help="drop samples where a joint is slower (sign(qd) of the Coulomb term is noise there) (default: 0, none; "
        "with --simulate 0.05, where MuJoCo's dry friction is softer than the Coulomb law)",
    )


def _columns(args: argparse.Namespace, joints: list[str]) -> dict[str, Any] | None:
    """The ``columns=`` of ``--time-column``, ``--position-columns`` and ``--effort-columns``, their counts checked."""
    out: dict[str, Any] = {}
    if args.time_column is not None:
        out["time"] = None if args.time_column.strip().lower() == "none" else args.time_column.strip()
    for group, flag in (("position", "--position-columns"), ("effort", "--effort-columns")):
        value = getattr(args, flag[2:].replace("-", "_"))
        if value is None:
            continue
        names = [c.strip() for c in value.split(",")]
        if len(names) != len(joints) or not all(names):
            raise DataError(
                f"{flag} needs {len(joints)} column names, one per joint ({', '.join(joints)}), got {value!r}"
            )
        out[group] = names
    return out or None


def _read(args: argparse.Namespace, model: Any, path: str, drive: Any) -> Any:
    from robotcal.io import read_torque_log

    return read_torque_log(
        path,
        model,
        drive=drive,
        effort=args.effort,
        effort_path=args.effort_data,
        sample_time=args.sample_time,
        time_tolerance=args.time_tolerance,
        exclude=[j.strip() for j in args.exclude.split(",")] if args.exclude else (),
        time_unit=args.time_unit,
        angle_unit=args.log_angle_unit,
        columns=_columns(args, model.joint_names),
    )


def read_log(args: argparse.Namespace, model: Any, path: str) -> Any:
    """The filtered :class:`~robotcal.measure.TorqueLog` of the log ``path`` read with the options of :func:`log_options`."""
    from robotcal.measure import filter_log

    drive = drive_options(args, model)
    try:
        log = _read(args, model, path, drive)
    except DataError as e:  # the log's angle unit is --log-angle-unit (--angle-unit is the model's)
        raise DataError(str(e).replace("angle_unit=", "log_angle_unit=")) from None
    return filter_log(
        log,
        cutoff=args.cutoff,
        order=args.filter_order,
        decimate=args.decimate,
        trim=args.trim,
        rest_velocity=args.rest_velocity,
        dead_band=args.dead_band or 0.0,
    )

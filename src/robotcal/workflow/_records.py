"""Typed, frozen records of a calibration's results: held-out accuracy, poses, and ``result.json``.

:class:`Holdout` is :attr:`CalibrationResult.holdout <robotcal.workflow.CalibrationResult>`,
:class:`Poses` its ``poses``, and :class:`ResultSummary` the ``result.json`` of a result
folder (:attr:`Bundle.summary <robotcal.workflow.Bundle>`), which the report and ``validate``
read by attribute. Each has ``to_dict()``, the JSON document exactly as ``result.json`` holds it
(the same keys, in the same order), and ``from_dict()``, which reads one back: for a document
robotcal wrote, ``from_dict(doc).to_dict() == doc``, key order included. Accuracy figures are
in mm, everything else SI (m, rad), as in the file.

A comparison's statistics come from :func:`robotcal.validation.compare_errors`; the records only
hold them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import Field, dataclass, field, fields, replace
from typing import Any

Doc = Mapping[str, Any]


def _list(x: Any) -> Any:
    """A record's tuples (nested too) as the lists of the JSON document; anything else as it is."""
    return [_list(v) for v in x] if isinstance(x, tuple) else x


def _tuple(x: Any) -> Any:
    """A JSON list (nested too) as the tuple a frozen record holds; None and anything else as it is."""
    return tuple(_tuple(v) for v in x) if isinstance(x, list) else x


@dataclass(frozen=True, kw_only=True)
class Stats:
    """Statistics of per-row error norms, mm (:func:`robotcal.validation.error_stats`).

    Attributes
    ----------
    count : int
        Rows.
    mean, rms, std, max, p95 : float
        Mean, root-mean-square, standard deviation, largest and 95th percentile, mm.
    """

    count: int
    mean: float
    rms: float
    std: float
    max: float
    p95: float

    @classmethod
    def from_dict(cls, d: Doc) -> Stats:
        """The statistics of ``d`` (an :class:`IntervalStats` when it holds ``rms_ci95``)."""
        if "rms_ci95" in d:
            return IntervalStats.from_dict(d)
        return cls(**{k: d[k] for k in ("count", "mean", "rms", "std", "max", "p95")})

    def to_dict(self) -> dict[str, Any]:
        """``{count, mean, rms, std, max, p95}``, mm."""
        return {
            "count": self.count,
            "mean": self.mean,
            "rms": self.rms,
            "std": self.std,
            "max": self.max,
            "p95": self.p95,
        }


@dataclass(frozen=True, kw_only=True)
class IntervalStats(Stats):
    """:class:`Stats` with the 95 % interval of the RMS, ``(low, high)`` in mm, or None (too few poses)."""

    rms_ci95: tuple[float, float] | None = None

    @classmethod
    def from_dict(cls, d: Doc) -> IntervalStats:
        return cls(
            **{k: d[k] for k in ("count", "mean", "rms", "std", "max", "p95")}, rms_ci95=_tuple(d.get("rms_ci95"))
        )

    def to_dict(self) -> dict[str, Any]:
        return {**super().to_dict(), "rms_ci95": _list(self.rms_ci95)}


@dataclass(frozen=True, kw_only=True)
class Difference:
    """RMS after minus before, mm, with its 95 % interval (or None) and how the intervals were made (or None)."""

    rms: float
    ci95: tuple[float, float] | None = None
    method: str | None = None

    @classmethod
    def from_dict(cls, d: Doc) -> Difference:
        return cls(rms=d["rms"], ci95=_tuple(d.get("ci95")), method=d.get("method"))

    def to_dict(self) -> dict[str, Any]:
        return {"rms": self.rms, "ci95": _list(self.ci95), "method": self.method}


@dataclass(frozen=True, kw_only=True)
class ErrorComparison:
    """A before/after comparison of the same rows (:func:`robotcal.validation.compare_errors`), mm.

    Attributes
    ----------
    count, poses : int
        Rows, and poses (a pose's markers are one draw).
    before, after : IntervalStats
        The frames-only and the calibrated model (``before_mm``, ``after_mm``).
    difference : Difference
        After minus before (``difference_mm``).
    verdict : str
        ``better``, ``worse``, ``not significant`` or ``too few poses``.
    confidence : float
        The intervals' level.
    kind : str or None
        The measurement block's kind (``point``, ``distance``, ``plane``), when the document names it.
    nominal : str or None
        Of the frames-only model against the nominal one: how the nominal model was placed
        (``registered``, ``as given``).
    outliers : Outliers or None
        The rows whose error no noise explains, and the same comparison without them
        (:func:`robotcal.validation.outlier_comparison`); None when none was flagged. The verdict
        above is the one on every row.
    """

    count: int
    poses: int
    before: IntervalStats
    after: IntervalStats
    difference: Difference
    verdict: str
    confidence: float = 0.95
    kind: str | None = None
    nominal: str | None = None
    outliers: Outliers | None = None

    @classmethod
    def from_dict(cls, d: Doc) -> ErrorComparison:
        return cls(
            count=d["count"],
            poses=d["poses"],
            before=IntervalStats.from_dict(d["before_mm"]),
            after=IntervalStats.from_dict(d["after_mm"]),
            difference=Difference.from_dict(d["difference_mm"]),
            verdict=d["verdict"],
            confidence=d.get("confidence", 0.95),
            kind=d.get("kind"),
            nominal=d.get("nominal"),
            outliers=Outliers.from_dict(d["outliers"]) if d.get("outliers") else None,
        )

    def to_dict(self) -> dict[str, Any]:
        labels = {k: v for k, v in (("kind", self.kind), ("nominal", self.nominal)) if v is not None}
        return (
            labels
            | {
                "count": self.count,
                "poses": self.poses,
                "before_mm": self.before.to_dict(),
                "after_mm": self.after.to_dict(),
                "confidence": self.confidence,
                "difference_mm": self.difference.to_dict(),
                "verdict": self.verdict,
            }
            | ({"outliers": self.outliers.to_dict()} if self.outliers is not None else {})
        )


@dataclass(frozen=True, kw_only=True)
class Outliers:
    """Held-out rows flagged as outliers, and the comparison without them (``outliers`` of a comparison).

    Attributes
    ----------
    rows : tuple of int
        The data's rows flagged.
    limit_mm : float
        The error norm after calibration above which a row is flagged, mm (the 99.9 % point of the noise).
    without : ErrorComparison
        The same figures, intervals and verdict on the other rows.
    """

    rows: tuple[int, ...]
    limit_mm: float
    without: ErrorComparison

    @classmethod
    def from_dict(cls, d: Doc) -> Outliers:
        return cls(rows=tuple(d["rows"]), limit_mm=d["limit_mm"], without=ErrorComparison.from_dict(d["without"]))

    def to_dict(self) -> dict[str, Any]:
        return {"rows": list(self.rows), "limit_mm": self.limit_mm, "without": self.without.to_dict()}


@dataclass(frozen=True, kw_only=True)
class Holdout:
    """The held-out accuracy of a calibration (``result.json``'s ``holdout``).

    Attributes
    ----------
    method : str
        ``holdout``, ``K-fold cross-validation`` or ``none`` (no rows held out).
    fraction : float or None
        The fraction held out (method ``holdout``).
    comparison : ErrorComparison or None
        Before against after on the held-out rows (of the first block, with several); None for ``none``.
    blocks : tuple of ErrorComparison
        One per measurement block with held-out rows (each with its ``kind``), when the data were
        not one set of points; else empty.
    """

    method: str
    fraction: float | None = None
    comparison: ErrorComparison | None = None
    blocks: tuple[ErrorComparison, ...] = ()

    @property
    def count(self) -> int:
        """Held-out rows (of the first block)."""
        return self.comparison.count if self.comparison is not None else 0

    @property
    def poses(self) -> int:
        """Held-out poses (of the first block)."""
        return self.comparison.poses if self.comparison is not None else 0

    @property
    def verdict(self) -> str | None:
        """The comparison's verdict (None with method ``none``)."""
        return self.comparison.verdict if self.comparison is not None else None

    @classmethod
    def from_dict(cls, d: Doc) -> Holdout:
        compared = "verdict" in d
        return cls(
            method=d["method"],
            fraction=d.get("fraction"),
            comparison=ErrorComparison.from_dict(d) if compared else None,
            blocks=tuple(ErrorComparison.from_dict(b) for b in d.get("blocks") or ()),
        )

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"method": self.method}
        if self.fraction is not None:
            out["fraction"] = self.fraction
        out |= self.comparison.to_dict() if self.comparison is not None else {"count": 0, "poses": 0}
        if self.blocks:
            out["blocks"] = [b.to_dict() for b in self.blocks]
        return out


@dataclass(frozen=True, kw_only=True)
class Poses:
    """Which rows were fitted and held out (``result.json``'s ``poses``), as the data's row numbers.

    Attributes
    ----------
    total : int
    used, held_out, outliers : tuple of int
        Rows fitted, held out, and flagged as outliers in the fit.
    fit_before, fit_after : Stats
        Fit residuals of the frames-only and the calibrated model, mm (``fit``).
    dropped : tuple of dict or None
        The rows the reader dropped (``row``, ``reason``); in ``result.json`` only.
    outlier_scores : tuple of float or None
        Each fitted row's outlier score; in ``result.json`` only.
    """

    total: int
    used: tuple[int, ...]
    held_out: tuple[int, ...]
    outliers: tuple[int, ...]
    fit_before: Stats
    fit_after: Stats
    dropped: tuple[dict[str, Any], ...] | None = None
    outlier_scores: tuple[float, ...] | None = None

    @classmethod
    def from_dict(cls, d: Doc) -> Poses:
        fit = d.get("fit") or {}
        empty = Stats(count=0, mean=0.0, rms=0.0, std=0.0, max=0.0, p95=0.0)
        return cls(
            total=d.get("total", len(d["used"]) + len(d["held_out"])),
            used=tuple(d["used"]),
            held_out=tuple(d["held_out"]),
            outliers=tuple(d.get("outliers", ())),
            fit_before=Stats.from_dict(fit["before_mm"]) if fit else empty,
            fit_after=Stats.from_dict(fit["after_mm"]) if fit else empty,
            dropped=None if d.get("dropped") is None else tuple(d["dropped"]),
            outlier_scores=_tuple(d.get("outlier_scores")),
        )

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "total": self.total,
            "used": list(self.used),
            "held_out": list(self.held_out),
            "outliers": list(self.outliers),
            "fit": {"before_mm": self.fit_before.to_dict(), "after_mm": self.fit_after.to_dict()},
        }
        if self.dropped is not None:
            out["dropped"] = list(self.dropped)
        if self.outlier_scores is not None:
            out["outlier_scores"] = list(self.outlier_scores)
        return out


class _Plain:
    """A record whose JSON keys are its field names, in its fields' order; a field with ``_OPTIONAL``
    metadata is left out of the document when it is None, a field with ``_RECORD`` metadata is that
    record's document (a list of them with ``_MANY``), and JSON lists are tuples in the record."""

    @classmethod
    def from_dict(cls, d: Doc) -> Any:
        return cls(**{f.name: _read_field(f, d[f.name]) for f in fields(cls) if f.name in d})  # type: ignore[arg-type]

    def to_dict(self) -> dict[str, Any]:
        out = {}
        for f in fields(self):  # type: ignore[arg-type]
            v = getattr(self, f.name)
            if v is None and f.metadata.get("optional"):
                continue
            out[f.name] = _write_field(f, v)
        return out


_OPTIONAL = {"optional": True}


def _record(kind: type, many: bool = False, **more: Any) -> Any:
    """The metadata of a field that holds a record of ``kind`` (a tuple of them with ``many``)."""
    return {"record": kind, "many": many, **more}


def _read_field(f: Field[Any], v: Any) -> Any:
    kind = f.metadata.get("record")
    if kind is None or v is None:
        return _tuple(v)
    return tuple(kind.from_dict(x) for x in v) if f.metadata["many"] else kind.from_dict(v)


def _write_field(f: Field[Any], v: Any) -> Any:
    if f.metadata.get("record") is None or v is None:
        return _list(v)
    return [x.to_dict() for x in v] if f.metadata["many"] else v.to_dict()


@dataclass(frozen=True, kw_only=True)
class FitResiduals(_Plain):
    """Statistics of the fit residuals (the fitted rows themselves: optimistic), before and after, mm."""

    label: str
    count: int
    before_mm: Stats = field(metadata=_record(Stats))
    after_mm: Stats = field(metadata=_record(Stats))


@dataclass(frozen=True, kw_only=True)
class FrameCheck(_Plain):
    """The check of ``frame="known"``: residual RMS per axis against its limit, and a registered frame's, mm."""

    passed: bool
    residual_rms_mm: float
    limit_mm: float
    limit_basis: str
    registered_rms_mm: float
    message: str | None = None


@dataclass(frozen=True, kw_only=True)
class FrameRule(_Plain):
    """The frame rule (``fit`` or ``known``) and what it means, the frame parameters it held, the frames-only
    model against the nominal one on the held-out rows (or None), the check of ``known`` (or None), and the
    parameters the registration fixed and no pose refines (absent where no registration ran)."""

    rule: str
    meaning: str = ""
    held: tuple[str, ...] = ()
    frames_vs_nominal: ErrorComparison | None = field(default=None, metadata=_record(ErrorComparison))
    check: FrameCheck | None = field(default=None, metadata=_record(FrameCheck))
    fixed_by_registration: tuple[str, ...] | None = field(default=None, metadata=_OPTIONAL)


@dataclass(frozen=True, kw_only=True)
class Written(_Plain):
    """Which model was written (``calibrated`` or ``frames-only``), whether the fallback was allowed, and why."""

    model: str
    fallback: bool = True
    reason: str = ""


@dataclass(frozen=True, kw_only=True)
class ParameterRow(_Plain):
    """An identified parameter: its name and unit, nominal and identified values and standard error (SI),
    and the parameter it stands for (a combination), when it is not itself."""

    name: str
    unit: str
    nominal: float
    identified: float
    std: float
    stands_for: str | None = field(default=None, metadata=_OPTIONAL)


@dataclass(frozen=True, kw_only=True)
class RegistrationSummary(_Plain):
    """The closed-form registration: the device frame (m, deg), tool point and markers (m), its RMS (mm)."""

    base_xyz_m: tuple[float, ...]
    base_rpy_deg: tuple[float, ...]
    tool_point_m: tuple[float, ...]
    markers_m: tuple[tuple[float, ...], ...] = ()
    rms_mm: float = 0.0
    iterations: int = 0
    registered: bool = True


@dataclass(frozen=True, kw_only=True)
class DeviceFrame(_Plain):
    """Where the device sees the robot after the fit (m, deg); the ``base_*`` fitted and those held."""

    xyz_m: tuple[float, ...]
    rpy_deg: tuple[float, ...]
    fitted: tuple[str, ...] = ()
    held: tuple[str, ...] = ()


@dataclass(frozen=True, kw_only=True)
class AccuracySummary(_Plain):
    """The task-space accuracy map: predicted position standard deviation over random configurations, mm."""

    samples: int
    mean_mm: float
    median_mm: float
    p95_mm: float
    max_mm: float


@dataclass(frozen=True, kw_only=True)
class CvPoint(_Plain):
    """One candidate set of ``parameters="auto"``: its size and names, cross-validated RMS and its
    standard error (mm), whether it was chosen, its excess squared error over the best (mm²) and how its
    folds were found (``linearised`` at one fit of the largest set, or ``refit``: :mod:`robotcal.workflow._fastcv`),
    and the fit rows a robust loss left out of the choice."""

    count: int
    parameters: tuple[str, ...]
    cv_rms_mm: float
    cv_se_mm: float
    chosen: bool = False
    excess_mse_mm2: float = 0.0
    excess_se_mm2: float = 0.0
    method: str = "refit"
    left_out_fit_rows: tuple[int, ...] | None = field(default=None, metadata=_OPTIONAL)
    """Under a robust loss, the fit rows no noise explains, left out of the choice
    (:mod:`robotcal.workflow._robustcv`); absent when none is."""


@dataclass(frozen=True, kw_only=True)
class Correlation(_Plain):
    """Two parameters whose estimates are highly correlated, and their correlation."""

    a: str
    b: str
    correlation: float


_TAIL = ("accuracy_map", "files")
"""The fields of ``result.json`` that the bundle adds after the calibration's document (and its extras)."""


@dataclass(frozen=True, kw_only=True)
class ResultSummary(_Plain):
    """``result.json``: the document of a result folder (:class:`~robotcal.workflow.Bundle`).

    Its fields are the document's keys (SI units; accuracy statistics in mm): see
    :meth:`robotcal.workflow.CalibrationResult.to_dict` for what each holds. Nested parts the
    report reads are records (:class:`Holdout`, :class:`Poses`, :class:`FrameRule`, ...); the
    reader's report (``read``), the prior, the identifiability report and the plausibility
    findings stay the dictionaries their writers give. Keys the calibration's document does not
    know (the provenance a caller passed, such as ``model_description``) are kept in ``extra``,
    in order, before ``accuracy_map`` and ``files``.
    """

    status: str
    message: str
    plausibility: Mapping[str, Any] | None = field(default=None, metadata=_OPTIONAL)
    model: str
    method: str = ""
    loss: str = ""
    model_source: str | None = None
    data: str | None = None
    read: Mapping[str, Any] | None = None
    seed: int
    quantities: tuple[str, ...]
    noise_sigmas: Mapping[str, float] | None = None
    exact_quantities: Mapping[str, Any] | None = field(default=None, metadata=_OPTIONAL)
    parameters_asked: str | None = None
    parameters: tuple[ParameterRow, ...] = field(metadata=_record(ParameterRow, many=True))
    prior: Mapping[str, Any] | None = None
    unidentifiable: tuple[str, ...]
    identifiability: Mapping[str, Any]
    holdout: Holdout = field(metadata=_record(Holdout))
    fit_residuals: FitResiduals | None = field(default=None, metadata=_record(FitResiduals))
    cv_curve: tuple[CvPoint, ...] = field(metadata=_record(CvPoint, many=True))
    registration: RegistrationSummary | None = field(default=None, metadata=_record(RegistrationSummary))
    device_frame: DeviceFrame | None = field(default=None, metadata=_record(DeviceFrame))
    iterations: int
    noise_sigma_m: float | None = None
    noise_sigma_rule: str | None = field(default=None, metadata=_OPTIONAL)
    high_correlations: tuple[Correlation, ...] = field(metadata=_record(Correlation, many=True))
    correlation: tuple[tuple[float, ...], ...]
    poses: Poses = field(metadata=_record(Poses))
    residuals_m: tuple[tuple[float, ...], ...]
    history: tuple[Mapping[str, Any], ...] = ()
    base_set_rounds: tuple[Any, ...] = ()
    scale_length: str | None = None
    frame: FrameRule | None = field(default=None, metadata=_record(FrameRule))
    model_written: Written | None = field(default=None, metadata=_record(Written))
    warnings: tuple[str, ...]
    extra: Mapping[str, Any] = field(default_factory=dict)
    accuracy_map: AccuracySummary | None = field(default=None, metadata=_record(AccuracySummary))
    files: tuple[str, ...]

    @classmethod
    def from_dict(cls, d: Doc) -> ResultSummary:
        """The record of a ``result.json`` document (checked first by
        :func:`robotcal.workflow._bundle.check_result_document`)."""
        known = {f.name for f in fields(cls)} - {"extra"}
        record: ResultSummary = super().from_dict(d)
        return replace(record, extra={k: v for k, v in d.items() if k not in known})

    def to_dict(self) -> dict[str, Any]:
        """The ``result.json`` document: the calibration's fields, the extras, then ``accuracy_map`` and ``files``."""
        out = super().to_dict()
        tail = {k: out.pop(k) for k in _TAIL}
        out.pop("extra")
        return out | dict(self.extra) | tail

"""The YAML robot description format: reading (strict, bounded) and writing."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray

from robotcal.core._errors import ModelError
from robotcal.core._safe_io import Limits, load_yaml, parse_number, short
from robotcal.core._transforms import matrix_to_rpy, xyz_rpy_to_matrix
from robotcal.model._robot import (
    _ANGLE_UNITS,
    _LENGTH_UNITS,
    CONVENTIONS,
    HAYATI_FIELDS,
    JOINT_FIELDS,
    JOINT_TYPES,
    Inertial,
    Joint,
    Mimic,
    RobotModel,
    inertia_problem,
    repair_inertia,
)


class _Reader:
    """Field access that names the file and the field in every error."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, where: str, msg: str) -> ModelError:
        return ModelError(f"{self.source}: {where}: {msg}")

    def number(self, d: Mapping[str, Any], key: str, where: str, default: float | None = None) -> float:
        if key not in d:
            if default is None:
                raise self.fail(where, f"missing field {short(key)}")
            return default
        return self._float(d[key], f"{where}.{key}")

    def _float(self, v: Any, where: str) -> float:
        # A quoted number is accepted, in the same plain ASCII decimal syntax as data files
        # (no 1_0, no non-ASCII digits, no hex or YAML 1.1 octal or sexagesimal forms).
        given = v
        if isinstance(v, str):
            parsed = parse_number(v.strip())
            if isinstance(parsed, str):
                raise self.fail(where, f"expected a number, got {short(v)} (plain ASCII decimals such as -1.5e-3 only)")
            v = parsed
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.fail(where, f"expected a number, got {short(v)}")
        try:
            v = float(v)
        except OverflowError:
            v = math.inf
        if not math.isfinite(v):
            huge = (
                math.isinf(v) and isinstance(given, (int, str)) and isinstance(parse_number(str(given).strip()), float)
            )
            raise self.fail(
                where, f"value is not finite ({short(given)}{' is beyond the float range' if huge else ''})"
            )
        return v

    def vector(
        self, d: Mapping[str, Any], key: str, where: str, length: int, default: Sequence[float] | None = None
    ) -> list[float]:
        if key not in d:
            if default is None:
                raise self.fail(where, f"missing field {short(key)}")
            return list(default)
        v = d[key]
        if not isinstance(v, (list, tuple)) or len(v) != length:
            raise self.fail(f"{where}.{key}", f"expected a list of {length} numbers, got {short(v)}")
        return [self._float(x, f"{where}.{key}[{k}]") for k, x in enumerate(v)]

    def limits(self, d: Mapping[str, Any], where: str) -> list[float]:
        """Joint limits: 2 numbers; ``-.inf`` and ``.inf`` (YAML's infinities) mean unlimited."""
        v = d.get("limits")
        if isinstance(v, (list, tuple)) and len(v) == 2:
            out = []
            for k, x in enumerate(v):
                if isinstance(x, float) and math.isinf(x):
                    out.append(x)
                elif isinstance(x, str) and x.strip().lower() in ("inf", "-inf", "+inf", ".inf", "-.inf", "+.inf"):
                    out.append(-math.inf if x.strip().startswith("-") else math.inf)
                else:
                    out.append(self._float(x, f"{where}.limits[{k}]"))
            return out
        return self.vector(d, "limits", where, 2)

    def choice(self, d: Mapping[str, Any], key: str, where: str, options: Sequence[str], default: str) -> str:
        v = d.get(key, default)
        if v not in options:
            raise self.fail(f"{where}.{key}", f"unknown value {short(v)}; use one of {', '.join(options)}")
        return str(v)


def _joint_or_fail(source: str, where: str, **fields: Any) -> Joint:
    try:
        return Joint(**fields)
    except ModelError as e:
        raise ModelError(f"{source}: {where}: {e}") from None


def warn_repair(message: str) -> None:
    """Warn (:class:`~robotcal.core._errors.RobotcalWarning`) that mass properties were made consistent."""
    import warnings

    from robotcal.core._errors import RobotcalWarning

    warnings.warn(message, RobotcalWarning, stacklevel=3)


def _parse(doc: Any, source: str, repair: bool = False) -> tuple[RobotModel, dict[str, float]]:
    r = _Reader(source)
    if not isinstance(doc, Mapping):
        raise ModelError(f"{source}: expected a mapping at the top level, got {type(doc).__name__}")
    known = {"name", "description", "units", "convention", "base", "tool", "joints", "as_built", "source", "markers"}
    unknown = sorted(set(doc) - known)
    if unknown:
        raise r.fail("top level", f"unknown field(s) {', '.join(map(str, unknown))}")
    name = doc.get("name")
    if not isinstance(name, str) or not name:
        raise r.fail("top level", "missing or empty field 'name'")
    units = doc.get("units", {}) or {}
    if not isinstance(units, Mapping):
        raise r.fail("units", "expected a mapping like {length: m, angle: deg}")
    lu = r.choice(units, "length", "units", tuple(_LENGTH_UNITS), "m")
    au = r.choice(units, "angle", "units", tuple(_ANGLE_UNITS), "rad")
    L, A = _LENGTH_UNITS[lu], _ANGLE_UNITS[au]
    default_conv = r.choice(doc, "convention", "top level", CONVENTIONS, "mdh")

    joints_doc = doc.get("joints")
    if not isinstance(joints_doc, list) or not joints_doc:
        raise r.fail("top level", "missing field 'joints' (a non-empty list)")
    joints = []
    for i, jd in enumerate(joints_doc, start=1):
        where = f"joints[{i}]"
        if not isinstance(jd, Mapping):
            raise r.fail(where, f"expected a mapping, got {short(jd)}")
        jknown = {
            "name",
            "type",
            "convention",
            *HAYATI_FIELDS,
            "hayati",
            "limits",
            "inertial",
            "origin",
            "axis",
            "axis_point",
            "mimic",
            "link",
        }
        junknown = sorted(set(jd) - jknown)
        if junknown:
            raise r.fail(where, f"unknown field(s) {', '.join(map(str, junknown))}")
        jtype = r.choice(jd, "type", where, JOINT_TYPES, "revolute")
        conv = r.choice(jd, "convention", where, CONVENTIONS, default_conv)
        jname = jd.get("name", f"joint{i}")
        if not isinstance(jname, str) or not jname:
            raise r.fail(f"{where}.name", f"expected a non-empty string, got {short(jname)}")
        urdf_row = conv == "urdf"
        values = {f: r.number(jd, f, where, default=0.0 if urdf_row else None) for f in JOINT_FIELDS}
        origin = axis = axis_point = None
        if urdf_row:
            od = jd.get("origin")
            if not isinstance(od, Mapping):
                raise r.fail(where, "a urdf joint needs 'origin: {xyz: [...], rpy: [...]}'")
            oxyz = np.array(r.vector(od, "xyz", f"{where}.origin", 3, default=(0, 0, 0))) * L
            orpy = np.array(r.vector(od, "rpy", f"{where}.origin", 3, default=(0, 0, 0))) * A
            origin = tuple(xyz_rpy_to_matrix(oxyz, orpy).ravel())
            axis = tuple(r.vector(jd, "axis", where, 3))
            if np.linalg.norm(axis) < 1e-9:
                raise r.fail(f"{where}.axis", "must not be zero")
            axis_point = tuple(v * L for v in r.vector(jd, "axis_point", where, 3, default=(0, 0, 0)))
        elif any(k in jd for k in ("origin", "axis", "axis_point")):
            raise r.fail(where, "origin, axis and axis_point belong to urdf joints (convention: urdf)")
        beta = r.number(jd, "beta", where) * A if "beta" in jd else None
        hayati = jd.get("hayati")
        if hayati is not None and not isinstance(hayati, bool):
            raise r.fail(f"{where}.hayati", f"expected true or false, got {short(hayati)}")
        if hayati is False and beta is not None:
            raise r.fail(where, "beta is given but hayati is false")
        scale_q = A if jtype == "revolute" else L
        lim = r.limits(jd, where)
        if not lim[0] < lim[1]:
            raise r.fail(f"{where}.limits", f"lower limit must be below upper limit, got {lim}")
        inertial = None
        if "inertial" in jd:
            idoc = jd["inertial"]
            if not isinstance(idoc, Mapping):
                raise r.fail(f"{where}.inertial", "expected a mapping with mass, com, inertia")
            iw = f"{where}.inertial"
            mass = r.number(idoc, "mass", iw)
            if mass <= 0 and not repair:
                raise r.fail(f"{iw}.mass", f"must be positive, got {mass}")
            com = r.vector(idoc, "com", iw, 3, default=(0.0, 0.0, 0.0))
            inertia = r.vector(idoc, "inertia", iw, 6)
            problem = inertia_problem(mass, inertia)
            fixed: tuple[float, tuple[float, ...]] | None = (mass, tuple(inertia))
            if problem and not repair:
                raise r.fail(
                    f"{iw}.inertia",
                    f"{problem} (ixx, iyy, izz, ixy, ixz, iyz); repair_inertia=True makes it consistent",
                )
            if problem or mass <= 0:
                fixed = repair_inertia(mass, inertia)
                warn_repair(
                    f"{source}: {where} ({jname}): {problem or 'mass is not positive'}; "
                    + ("repaired" if fixed else "the link is taken as massless")
                )
            if fixed is not None:
                inertial = Inertial(fixed[0], tuple(c * L for c in com), tuple(v * L * L for v in fixed[1]))  # type: ignore[arg-type]
        mimic = None
        if "mimic" in jd:
            md = jd["mimic"]
            if not isinstance(md, Mapping) or not isinstance(md.get("joint"), str) or set(md) - {"joint", "multiplier"}:
                raise r.fail(f"{where}.mimic", "expected {joint: LEADER, multiplier: M} (the offset is theta or d)")
            mimic = Mimic(md["joint"], r.number(md, "multiplier", f"{where}.mimic", default=1.0))
        link = jd.get("link", "")
        if not isinstance(link, str):
            raise r.fail(f"{where}.link", f"expected a link name, got {link!r}")
        joints.append(
            _joint_or_fail(
                source,
                where,
                name=jname,
                theta=values["theta"] * A,
                d=values["d"] * L,
                a=values["a"] * L,
                alpha=values["alpha"] * A,
                type=jtype,
                convention=conv,
                limits=(lim[0] * scale_q, lim[1] * scale_q),
                inertial=inertial,
                beta=beta,
                hayati=hayati,
                origin=origin,
                axis=axis if axis is not None else (0.0, 0.0, 1.0),
                axis_point=axis_point if axis_point is not None else (0.0, 0.0, 0.0),
                mimic=mimic,
                link=link,
            )
        )

    def frame(key: str) -> NDArray[np.float64]:
        fd = doc.get(key, {}) or {}
        if not isinstance(fd, Mapping):
            raise r.fail(key, "expected a mapping with xyz and rpy")
        extra = sorted(set(fd) - {"xyz", "rpy"})
        if extra:
            raise r.fail(key, f"unknown field(s) {', '.join(map(str, extra))}")
        xyz = np.array(r.vector(fd, "xyz", key, 3, default=(0, 0, 0))) * L
        rpy = np.array(r.vector(fd, "rpy", key, 3, default=(0, 0, 0))) * A
        return xyz_rpy_to_matrix(xyz, rpy)

    desc = doc.get("description", "") or ""
    if doc.get("source"):
        desc = f"{desc}\nSource: {doc['source']}".strip()
    mk = doc.get("markers") or []
    if not isinstance(mk, list):
        raise r.fail("markers", "expected a list of [x, y, z] points in the tool frame")
    markers = tuple(tuple(v * L for v in r.vector({"m": m}, "m", f"markers[{k + 2}]", 3)) for k, m in enumerate(mk))
    try:
        model = RobotModel(
            name=name,
            joints=tuple(joints),
            base=frame("base"),
            tool=frame("tool"),
            description=str(desc),
            markers=markers,  # type: ignore[arg-type]  # RobotModel checks that each has 3 values
        )
    except ModelError as e:
        raise ModelError(f"{source}: {e}") from None

    as_built: dict[str, float] = {}
    ab = doc.get("as_built") or {}
    if not isinstance(ab, Mapping):
        raise r.fail("as_built", "expected a mapping of parameter name to value")
    for pname in ab:
        if not isinstance(pname, str) or pname not in model.parameter_names:
            raise r.fail("as_built", f"unknown parameter {short(pname)}")
        val = r.number(ab, pname, "as_built")
        unit = model.parameter_units[model.parameter_index(pname)]
        as_built[pname] = val * {"m": L, "rad": A, "m/rad": L / A, "rad/m": A / L}.get(unit, 1.0)  # "1": a ratio
    return model, as_built


def _read_yaml(path: str | Path, limits: Limits | None = None) -> tuple[Any, str]:
    # Regular files only, bounded size, depth and alias expansion (robotcal.core._safe_io).
    return load_yaml(path, "model file", limits), str(Path(path))


def load_model(path: str | Path, *, repair_inertia: bool = False, limits: Limits | None = None) -> RobotModel:
    """Load the nominal (design) robot of a YAML description file.

    Parameters
    ----------
    path : str or Path
    repair_inertia : bool
        Make physically invalid mass properties consistent (with a warning) instead of raising.
    limits : robotcal.core._safe_io.Limits, optional
        Bounds on size, depth and alias expansion (default: the module constants, raised by
        the environment).

    Raises
    ------
    ModelError
        Naming the file and field, for any missing, malformed or non-finite entry, or a file
        beyond the limits.
    """
    doc, src = _read_yaml(path, limits)
    return _parse(doc, src, repair_inertia)[0]


def load_as_built(path: str | Path, *, repair_inertia: bool = False, limits: Limits | None = None) -> RobotModel:
    """Load the *as-built* robot of a description file: the nominal robot with its ``as_built`` values.

    This is the simulated truth of a study. Keep it apart from the model being calibrated.

    Raises
    ------
    ModelError
        If the file has no ``as_built`` section or is malformed.
    """
    doc, src = _read_yaml(path, limits)
    model, as_built = _parse(doc, src, repair_inertia)
    if not as_built:
        raise ModelError(f"{src}: no 'as_built' section")
    return model.with_parameters(as_built)


def model_to_dict(model: RobotModel) -> dict[str, Any]:
    """The YAML document of ``model`` (lengths in m, angles in degrees)."""
    deg = 180.0 / math.pi

    def frame(T: NDArray[np.float64]) -> dict[str, list[float]]:
        return {"xyz": [float(v) for v in T[:3, 3]], "rpy": [float(v) * deg for v in matrix_to_rpy(T[:3, :3])]}

    joints = []
    for j in model.joints:
        q_scale = deg if j.revolute else 1.0
        jd: dict[str, Any] = {"name": j.name, "type": j.type, "convention": j.convention}
        if j.convention == "urdf":
            jd.update(origin=frame(j.origin_matrix), axis=list(j.axis), axis_point=list(j.axis_point))
            jd["theta" if j.revolute else "d"] = j.theta * deg if j.revolute else j.d
        else:
            jd.update(theta=j.theta * deg, d=j.d, a=j.a, alpha=j.alpha * deg)
        jd["limits"] = [j.limits[0] * q_scale, j.limits[1] * q_scale]
        if j.beta is not None:
            jd["beta"] = j.beta * deg
        elif j.hayati is False:
            jd["hayati"] = False
        if j.inertial is not None:
            jd["inertial"] = {"mass": j.inertial.mass, "com": list(j.inertial.com), "inertia": list(j.inertial.inertia)}
        if j.mimic is not None:
            jd["mimic"] = {"joint": j.mimic.joint, "multiplier": j.mimic.multiplier}
        if j.link:
            jd["link"] = j.link
        joints.append(jd)
    doc: dict[str, Any] = {
        "name": model.name,
        "description": model.description,
        "units": {"length": "m", "angle": "deg"},
        "base": frame(model.base),
        "tool": frame(model.tool),
        "joints": joints,
    }
    if model.markers:
        doc["markers"] = [list(m) for m in model.markers]
    return doc


def save_model(model: RobotModel, path: str | Path) -> None:
    """Write ``model`` as a YAML description (lengths in m, angles in degrees)."""
    Path(path).write_text(yaml.safe_dump(model_to_dict(model), sort_keys=False), encoding="utf-8")

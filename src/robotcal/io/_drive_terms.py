"""The joint friction, rotor inertia and coupled motors' terms in the written URDF and MJCF: what each holds.

A robot with the dynamic families (:func:`robotcal.model.with_dynamics`, :func:`robotcal.model.with_motors`)
carries per joint viscous ``fv``, Coulomb ``fc``, offset ``fo`` and armature ``Ia``, and per coupled motor
``Iam``, ``fvm``, ``fcm`` acting at the motor's speed ``(C qd)_m``. The YAML description holds them all (the
families' values, exactly). The other formats hold part:

========================  ==============================================  ====================================
term                      MJCF                                            URDF
========================  ==============================================  ====================================
``fv`` (N m s/rad)        joint ``damping``                               ``<dynamics damping>``
``fc`` (N m)              joint ``frictionloss`` (a soft dry friction)    ``<dynamics friction>``
``Ia`` (kg m^2)           joint ``armature``                              none
``fo`` (N m)              none                                            none
``Iam, fvm, fcm``         fixed ``<tendon>`` ``motor{m}`` over the        none
                          joints it turns (``coef`` C[m, j]), its
                          ``armature``, ``damping``, ``frictionloss``
========================  ==============================================  ====================================

:func:`format_losses` says what a format leaves out, naming the joints and parameters; the writers warn with
it once per file and a result bundle states it in ``result.json``. MuJoCo has no negative drive term (a
negative damping feeds energy in, a negative ``frictionloss`` is ignored, a negative tendon armature is
refused): :func:`nonnegative_drive` writes such an identified value (a plain fit can give one) as 0, named.

Reading a URDF or MJCF takes them back (:func:`with_read_drive`, :func:`with_read_motors`): what the table
says each holds becomes the nominal values of the friction and motor families, whatever wrote the file; what
no row or coupled motor can hold (a fixed URDF joint's ``<dynamics>``, a tendon that is no coupled motor of the
chain) is one warning naming it and its values. A file without drive terms gets no family.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robotcal.core import RobotcalWarning
from robotcal.model import RobotModel

NEGATIVE_FIELDS = ("fv", "fc", "Ia", "Iam", "fvm", "fcm")
"""The drive terms MuJoCo holds only when they are >= 0 (``fo``, a constant, may have either sign)."""


def _values(model: RobotModel, kind: str) -> dict[str, float]:
    fam = next((f for f in model.families if f.kind == kind), None)
    return {} if fam is None else {p.name: float(p.nominal) for p in fam.params(model)}


def _field(name: str) -> str:
    return name.rstrip("0123456789")


def negative_drive_terms(model: RobotModel) -> list[str]:
    """The friction and motor family's parameters below 0 that MuJoCo cannot hold (:data:`NEGATIVE_FIELDS`)."""
    vals = _values(model, "friction") | _values(model, "motor")
    return [k for k, v in vals.items() if _field(k) in NEGATIVE_FIELDS and v < 0]


def nonnegative_drive(model: RobotModel) -> RobotModel:
    """``model`` with every negative drive term (:func:`negative_drive_terms`) set to 0: the MJCF's robot."""
    bad = negative_drive_terms(model)
    return model.with_parameters({k: 0.0 for k in bad}) if bad else model


def format_losses(model: RobotModel, fmt: str) -> list[str]:
    """What ``fmt`` (``"URDF"`` or ``"MJCF"``) leaves out of ``model``'s drive terms, one sentence per kind.

    Returns
    -------
    list of str
        Empty when the file holds them all (see the module's table): URDF drops the armature ``Ia``, the
        offsets ``fo`` and the coupled motors' terms; MJCF drops the offsets and writes negative terms as 0.
    """
    fr, mo = _values(model, "friction"), _values(model, "motor")
    names = [j.name for j in model.joints]

    def joints(field: str) -> str:
        hit = [
            f"{names[int(k[len(field) :]) - 1]!r} ({k} = {v:.4g})" for k, v in fr.items() if _field(k) == field and v
        ]
        return ", ".join(hit)

    out = []
    if fmt == "URDF" and joints("Ia"):
        out.append(f"URDF has no rotor inertia (armature): left out for joint(s) {joints('Ia')}")
    if fmt == "URDF" and any(mo.values()):
        terms = "; ".join(
            f"{t['name']} turning {', '.join(repr(j) for j, _ in t['joints'])}: "
            + ", ".join(f"{k} = {mo[k]:.4g}" for k in (f"{f}{t['name'][5:]}" for f in ("Iam", "fvm", "fcm")))
            for t in motor_tendons(model)
        )
        out.append(f"URDF has no coupled motor (one motor turning several joints): left out {terms}")
    if joints("fo"):
        out.append(f"{fmt} has no constant joint torque: the offset(s) of joint(s) {joints('fo')} are left out")
    bad = negative_drive_terms(model) if fmt == "MJCF" else []
    if bad:
        vals = fr | mo
        out.append(
            "MuJoCo has no negative damping, frictionloss or armature (a plain fit's value, no real drive's): "
            f"{', '.join(f'{k} = {vals[k]:.4g}' for k in bad)} written as 0"
        )
    return out


def warn_losses(model: RobotModel, fmt: str) -> None:
    """One :class:`~robotcal.core._errors.RobotcalWarning` with :func:`format_losses` (none when nothing is lost)."""
    lost = format_losses(model, fmt)
    if lost:
        warnings.warn(
            f"model {model.name!r}: {'; '.join(lost)} (save_model's YAML keeps them)", RobotcalWarning, stacklevel=3
        )


def motor_tendons(model: RobotModel) -> list[dict[str, Any]]:
    """Per coupled motor of the motor family, its tendon: ``name`` (``motor{m}``), ``joints`` [(name, C[m, j])],
    ``armature`` (``Iam``), ``damping`` (``fvm``) and ``frictionloss`` (``fcm``), SI; empty without the family."""
    from robotcal.model import Motors, coupled_motors

    fam = next((f for f in model.families if isinstance(f, Motors)), None)
    if fam is None:
        return []
    C: NDArray[np.float64] = np.array(fam.coupling, dtype=np.float64)
    vals = _values(model, "motor")
    names = list(model.joint_names)
    return [
        {
            "name": f"motor{m + 1}",
            "joints": [(names[j], float(C[m, j])) for j in np.flatnonzero(C[m])],
            "armature": vals[f"Iam{m + 1}"],
            "damping": vals[f"fvm{m + 1}"],
            "frictionloss": vals[f"fcm{m + 1}"],
        }
        for m in coupled_motors(C)
    ]


# ----------------------------------------------------------------------------- reading


def with_read_drive(model: RobotModel, values: dict[str, float]) -> RobotModel:
    """``model`` with the friction family of the drive terms a URDF or MJCF file gives its joints.

    Parameters
    ----------
    model : RobotModel
        The file's robot, without a friction family.
    values : dict of str to float
        ``fv{i}``, ``fc{i}``, ``Ia{i}`` (chain rows, 1-based; SI) as the file says them; zeros are left out.

    Returns
    -------
    RobotModel
        ``model`` itself when every value is 0 (a file without drive terms loads as before); else with the
        :class:`~robotcal.model.Friction` family whose nominal values they are. The family is fitted only
        when asked for by name (``friction``): a kinematic calibration leaves it as the file says.
    """
    from robotcal.model import Friction

    kept = {k: float(v) for k, v in values.items() if v != 0}
    return model.with_family(Friction(values=tuple(kept.items()))) if kept else model


def _motor_row(model: RobotModel, t: dict[str, Any], taken: set[int]) -> tuple[int | None, str]:
    """The coupling row (0-based motor) of tendon ``t`` and why not (None): ``motor{m}``'s m, else its last joint's."""
    names = list(model.joint_names)
    if t.get("why"):
        return None, t["why"]
    outside = [j for j, _ in t["joints"] if j not in names]
    if outside:
        return (
            None,
            f"it also turns joint(s) {', '.join(map(repr, outside))}, which are no independent joint of the chain",
        )
    if len({j for j, _ in t["joints"]}) < 2:
        return None, "it turns one joint only (no coupled motor)"
    digits = t["name"][5:] if t["name"].startswith("motor") else ""
    m = int(digits) - 1 if digits.isdigit() and 0 < int(digits) <= len(names) else names.index(t["joints"][-1][0])
    if m in taken:
        return None, f"another tendon is motor {m + 1} already"
    return m, ""


def with_read_motors(model: RobotModel, tendons: list[dict[str, Any]], src: str) -> RobotModel:
    """``model`` with the motor family of an MJCF's fixed tendons (:func:`motor_tendons`' inverse).

    Parameters
    ----------
    model : RobotModel
    tendons : list of dict
        Per fixed tendon with a drive term: ``name``, ``joints`` [(joint name, coef)], ``armature``,
        ``damping``, ``frictionloss`` (SI), as :func:`motor_tendons` gives them.
    src : str
        The file, for the warning.

    Returns
    -------
    RobotModel
        A tendon over several independent joints of the chain is a coupled motor: row m of the coupling C
        (motors by joints, the identity elsewhere) holds its coefficients, and ``Iam{m}``, ``fvm{m}``,
        ``fcm{m}`` its armature, damping and frictionloss; m is the ``m`` of a tendon named ``motor{m}`` (as
        :func:`robotcal.io.mjcf_string` writes it), else the row of its last joint. Any other tendon's terms
        are left out, with one :class:`~robotcal.core._errors.RobotcalWarning` naming the tendon, why and the values.
    """
    from robotcal.model import with_motors

    C = np.eye(model.n_joints)
    values: dict[str, float] = {}
    taken: set[int] = set()
    lost: list[str] = []
    names = list(model.joint_names)
    for t in tendons:
        m, why = _motor_row(model, t, taken)
        terms = {f: float(t[k]) for f, k in zip(("Iam", "fvm", "fcm"), ("armature", "damping", "frictionloss"))}
        if m is None:
            shown = ", ".join(f"{k} {t[k]:.6g}" for k in ("armature", "damping", "frictionloss") if t[k])
            lost.append(f"tendon {t['name']!r} ({shown}): {why}")
            continue
        taken.add(m)
        C[m] = 0.0
        for j, coef in t["joints"]:
            C[m, names.index(j)] += coef
        values |= {f"{f}{m + 1}": v for f, v in terms.items()}
    if lost:
        warnings.warn(
            RobotcalWarning(f"{src}: drive terms left out (no coupled motor of the chain): {'; '.join(lost)}"),
            stacklevel=3,  # the reader's caller
        )
    return with_motors(model, C, values) if taken else model

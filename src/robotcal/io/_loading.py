"""Loading a robot description from whatever the user names: built-in, YAML, URDF or MJCF.

:func:`load_robot` is the one entry point that every command uses, so a chain is chosen the
same way everywhere (``base_link``, ``tip_link``, ``tip_site``, ``repair_inertia``).
"""

from __future__ import annotations

from pathlib import Path

from robotcal.core import Limits, ModelError, with_limits
from robotcal.io._builtin import resolve_model_path
from robotcal.io._yaml import load_as_built, load_model
from robotcal.model import RobotModel


@with_limits
def load_robot(
    spec: str | Path,
    *,
    base_link: str | None = None,
    tip_link: str | None = None,
    tip_site: str | None = None,
    as_built: bool = False,
    repair_inertia: bool = False,
    kinematic: bool = False,
    limits: Limits | None = None,
) -> RobotModel:
    """A robot from a built-in name or a file, by its extension.

    Parameters
    ----------
    spec : str or Path
        Built-in name, ``.yaml``/``.yml`` description, ``.urdf`` or MJCF ``.xml``.
    base_link, tip_link : str, optional
        URDF: the chain's ends (default: the root, and the only leaf). MJCF: ``tip_link`` names
        the tip body; the chain starts at the world.
    tip_site : str, optional
        MJCF: the site whose frame is the tool frame.
    as_built : bool
        YAML and built-in only: the as-built robot of the file's ``as_built`` section.
    repair_inertia : bool
        Make physically invalid inertias consistent, with a
        :class:`~robotcal.core._errors.RobotcalWarning` naming the link, instead of raising.
    kinematic : bool
        The caller uses the kinematics only (pose design, identification, validation):
        physically invalid inertias are a warning naming the link instead of an error, and are
        kept as given (an MJCF's are made consistent, as MuJoCo compiles no other). The
        simulator refuses them (``repair_inertia`` is for a simulation).
    limits : robotcal.core._safe_io.Limits, optional
        Bounds on the file's size and nesting (and YAML alias expansion), applied by
        ``@with_limits`` to every reader called; default: the constants of
        :mod:`robotcal.core._safe_io`, raised by the environment. Anything that is not a regular file
        is refused before it is read.

    Raises
    ------
    ModelError
        Naming the file and what is wrong; chain errors say which parameter to pass.
    """
    p = Path(spec)
    suffix = p.suffix.lower()
    _check_options(spec, suffix, as_built, base_link, tip_link, tip_site)
    if suffix == ".urdf":
        from robotcal.io._urdf import read_urdf

        return read_urdf(p, base_link=base_link, tip_link=tip_link, repair_inertia=repair_inertia, kinematic=kinematic)
    if suffix == ".xml":
        from robotcal.io._mjcf import read_mjcf

        return read_mjcf(p, tip_body=tip_link, tip_site=tip_site, repair_inertia=repair_inertia, kinematic=kinematic)
    path = resolve_model_path(spec)
    if as_built:
        return load_as_built(path, repair_inertia=repair_inertia, kinematic=kinematic)
    return load_model(path, repair_inertia=repair_inertia, kinematic=kinematic)


def _check_options(
    spec: str | Path, suffix: str, as_built: bool, base_link: str | None, tip_link: str | None, tip_site: str | None
) -> None:
    """Refuse the options of :func:`load_robot` that do not apply to the file's kind, naming them."""
    p = Path(spec)
    if suffix == ".urdf":
        if as_built:
            raise ModelError(f"{p}: a URDF has no as-built section")
        if tip_site:
            raise ModelError(f"{p}: tip_site= applies to MJCF files; in a URDF, pass the tool link as tip_link=")
    elif suffix == ".xml":
        if as_built:
            raise ModelError(f"{p}: an MJCF file has no as-built section")
        if base_link:
            raise ModelError(f"{p}: base_link= applies to URDF files; an MJCF chain starts at the world body")
    elif base_link or tip_link or tip_site:
        raise ModelError(f"{spec}: base_link=, tip_link= and tip_site= apply to URDF and MJCF files only")

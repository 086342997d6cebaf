"""Loading a robot description from whatever the user names: built-in, YAML, URDF or MJCF."""

from __future__ import annotations

from pathlib import Path

from robotcal.builtin import resolve_model_path
from robotcal.errors import ModelError
from robotcal.robot import RobotModel, load_as_built, load_model
from robotcal.safe_io import Limits, with_limits


@with_limits
def load_robot(spec: str | Path, *, base_link: str | None = None, tip_link: str | None = None,
               tip_site: str | None = None, as_built: bool = False, limits: Limits | None = None) -> RobotModel:
    """A robot from a built-in name or a file, by its extension.

    Parameters
    ----------
    spec : str or Path
        Built-in name, ``.yaml``/``.yml`` description, ``.urdf`` or MJCF ``.xml``.
    base_link, tip_link : str, optional
        URDF: the chain's ends. MJCF: ``tip_link`` names the tip body.
    tip_site : str, optional
        MJCF: the site whose frame is the tool frame.
    as_built : bool
        YAML and built-in only: the as-built robot of the file's ``as_built`` section.
    limits : robotcal.safe_io.Limits, optional
        Bounds on the file's size and nesting (and YAML alias expansion), applied by
        ``@with_limits`` to every reader called; default: the constants of
        :mod:`robotcal.safe_io`, raised by the environment. Anything that is not a regular file
        is refused before it is read.
    """
    p = Path(spec)
    suffix = p.suffix.lower()
    if suffix == ".urdf":
        if as_built:
            raise ModelError(f"{p}: a URDF has no as-built section")
        from robotcal.urdf import read_urdf

        return read_urdf(p, base_link=base_link, tip_link=tip_link)
    if suffix == ".xml":
        if as_built:
            raise ModelError(f"{p}: an MJCF file has no as-built section")
        from robotcal.mjcf import read_mjcf

        return read_mjcf(p, tip_body=tip_link, tip_site=tip_site)
    if base_link or tip_link or tip_site:
        raise ModelError(f"{spec}: --base-link, --tip-link and --tip-site apply to URDF and MJCF files only")
    path = resolve_model_path(spec)
    return load_as_built(path) if as_built else load_model(path)

"""The native measurement file: ``.npz`` (numpy, no pickles) with each block's arrays in SI and a JSON ``meta``.

The meta holds the format name and version, the robot, units, device, date, noise and joint names.
Each block's arrays and its entry in the meta are its type's (:class:`~robotcal.io._columns.FileColumns`,
:mod:`robotcal.io._registry`): points write ``q``, ``position`` (and ``time``, ``command``,
``orientation``, ``marker``) with their meta as the file's; plane contacts add ``plane_q`` and
``plane_index`` (names in ``meta['planes']``), distances ``distance_q``, ``distance_pairs`` and
``distance_length`` (``meta['distances']``), and ``meta['blocks']`` then lists the blocks.
:func:`write_native` writes it (atomically), :func:`read_native` reads it.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import IO, Any

import numpy as np
from numpy.typing import NDArray

from robotcal.core import DataError, Limits, current_limits, open_regular, short
from robotcal.io._files import write_npz_atomic
from robotcal.io._registry import _blocks, _kinds, columns_of
from robotcal.io._roles import ReadReport
from robotcal.measure import check_joint_limits
from robotcal.model import RobotModel

NATIVE_FORMAT = "robotcal-measurements"
NATIVE_VERSION = 1


def write_native(path: str | Path, data: Any, model: RobotModel | None = None, **meta: Any) -> Path:
    """Write measurements in the native ``.npz`` format (SI units, JSON metadata), atomically.

    Parameters
    ----------
    path : str or Path
    data : Measurements, PlaneContacts, DistanceData, a registered type or list of them
        One block of each type at most. A points-only file is as it always was; plane contacts add
        the arrays ``plane_q`` (N, n) and ``plane_index`` (N,), distances ``distance_q`` (P, n),
        ``distance_pairs`` (M, 2) and ``distance_length`` (M,), a registered type its own arrays,
        and the metadata then lists the ``blocks``.
    model : RobotModel, optional
        The robot measured (its name and joint names go into the metadata).
    **meta
        More metadata (device, date, noise, ...); must be JSON-serialisable.
    """
    p = Path(path)
    parts = [(spec, *spec.to_arrays(block)) for spec, _, block in _blocks(data)]
    file_meta = {k: v for spec, _, info in parts if spec.file_meta for k, v in info.items()}
    info_all = {
        "format": NATIVE_FORMAT,
        "version": NATIVE_VERSION,
        "units": {"length": "m", "angle": "rad"},
        **file_meta,
        **meta,
    }
    names = [spec.block for spec, _, _ in parts]
    if names != ["points"]:
        info_all["blocks"] = names
    if model is not None:
        info_all.update(robot=model.name, joint_names=list(model.joint_names))
    arrays: dict[str, Any] = {}
    for spec, block_arrays, info in parts:
        arrays.update(block_arrays)
        if not spec.file_meta:
            info_all[spec.block] = info
    arrays["meta"] = np.array(json.dumps(info_all, allow_nan=False))
    write_npz_atomic(p, arrays)
    return p


def _npz_arrays(path: str | Path, lim: Limits) -> dict[str, NDArray]:
    """The arrays of an ``.npz`` file, refusing pickles and more than ``max_data_bytes`` in all."""
    cap = lim.max_data_bytes
    with open_regular(path, "measurement file", cap, error=DataError, limit_name="max_data_bytes") as f:
        return npz_arrays(f, str(path), lim)


def npz_arrays(f: IO[bytes], src: str, lim: Limits, what: str = "robotcal measurement file") -> dict[str, NDArray]:
    """The arrays of an opened ``.npz`` file (or bytes in a ``BytesIO``), read as untrusted input.

    At most 64 entries, each a numpy array (``.npy``) without Python objects, and at most the
    ``max_data_bytes`` limit in all once decompressed (no zip bomb).

    Raises
    ------
    DataError
        Naming ``src`` and what is wrong.
    """
    cap = lim.max_data_bytes
    try:
        arrays: dict[str, NDArray] = {}
        total = 0
        with zipfile.ZipFile(f) as zf:
            infos = zf.infolist()
            if len(infos) > 64:
                raise DataError(f"{src}: {len(infos)} entries: not a {what}")
            for info in infos:
                if not info.filename.endswith(".npy"):
                    raise DataError(f"{src}: entry {info.filename!r} is not a numpy array")
                with zf.open(info) as m:
                    version = np.lib.format.read_magic(m)
                    read_header = (
                        np.lib.format.read_array_header_1_0
                        if version == (1, 0)
                        else np.lib.format.read_array_header_2_0
                    )
                    shape, _, dtype = read_header(m)
                    if dtype.hasobject:
                        raise DataError(f"{src}: entry {info.filename!r} holds Python objects (pickles are refused)")
                    total += int(np.prod(shape, dtype=object)) * dtype.itemsize
                    if total > cap:
                        raise DataError(
                            f"{src}: the arrays hold more than the limit of {cap} bytes; {lim.hint('max_data_bytes')}"
                        )
                with zf.open(info) as m:
                    arrays[info.filename[:-4]] = np.lib.format.read_array(m, allow_pickle=False)
        return arrays
    except DataError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, RuntimeError) as e:
        raise DataError(f"{src}: not a readable .npz file ({' '.join(str(e).split())[:200]})") from None


def _native_blocks(arrays: dict[str, NDArray], meta: dict[str, Any], src: str) -> list[Any]:
    """The blocks of a native file's arrays and metadata (``blocks`` absent: points only), in the registry's order."""
    specs = {spec.block: spec for spec, _ in _kinds()}
    kinds = meta.get("blocks", ["points"])
    if not (isinstance(kinds, list) and kinds and all(isinstance(k, str) and k in specs for k in kinds)):
        raise DataError(f"{src}: meta 'blocks' {short(kinds)} is not a list of {', '.join(specs)}")
    for k in (k for kind in kinds for k in specs[kind].arrays):
        if k not in arrays:
            raise DataError(f"{src}: the array {k!r} is missing")
    for k, a in arrays.items():
        if a.dtype.kind not in ("f", "i", "u") and not (k == "marker" and a.dtype.kind == "b"):
            raise DataError(f"{src}: the array {k!r} holds {a.dtype} values, not real numbers")
    blocks: list[Any] = []
    try:
        for block, spec in specs.items():
            if block in kinds:
                info = meta[block] if isinstance(meta.get(block), dict) else {}
                blocks.append(spec.from_arrays(arrays, info, meta))
    except (DataError, ValueError, TypeError) as e:
        raise DataError(f"{src}: {' '.join(str(e).split())[:200]}") from None
    return blocks


def read_native(
    path: str | Path, model: RobotModel | None = None, *, joint_limits: str = "warn", limits: Limits | None = None
) -> tuple[Any, ReadReport]:
    """Read a native ``.npz`` measurement file; checks it against ``model`` when given.

    ``joint_limits`` is as for :func:`read_csv`; a native file's rows are numbered from 0.
    Returns what :func:`write_native` was given: :class:`Measurements` for a points file, else
    the one block or the list of blocks (points, plane contacts, distances).

    The file must be a regular file within ``limits`` (file size, and the arrays' total size:
    no zip bomb); object arrays (pickles) are refused.
    """
    p = Path(path)
    src = str(p)
    arrays = _npz_arrays(p, current_limits(limits))
    try:
        meta = json.loads(str(arrays.pop("meta")))
    except (KeyError, ValueError, RecursionError):
        meta = None
    if not isinstance(meta, dict):
        raise DataError(f"{src}: no valid 'meta' entry: not a robotcal measurement file")
    if meta.get("format") != NATIVE_FORMAT:
        raise DataError(f"{src}: format {short(meta.get('format'))} is not {NATIVE_FORMAT!r}")
    names = meta.get("joint_names")
    if names is not None and not (isinstance(names, list) and all(isinstance(n, str) for n in names)):
        raise DataError(f"{src}: meta 'joint_names' is not a list of names")
    blocks = _native_blocks(arrays, meta, src)
    q = np.vstack([b.q for b in blocks]) if len({b.q.shape[1] for b in blocks}) == 1 else None
    if q is None:
        raise DataError(f"{src}: the blocks hold different numbers of joints")
    if model is not None:
        if q.shape[1] != model.n_joints:
            raise DataError(f"{src}: {q.shape[1]} joints in the file, model {model.name!r} has {model.n_joints}")
        if names and list(names) != list(model.joint_names):
            raise DataError(
                f"{src}: joint names {short(names, 200)} differ from those of model {model.name!r} "
                f"{list(model.joint_names)}"
            )
    rows = sum(len(b) for b in blocks)
    specs = [columns_of(b) for b in blocks]
    points = blocks[0] if specs[0].block == "points" else None  # the report's position columns are the points'
    report = ReadReport(
        path=src,
        rows=rows,
        used=rows,
        units={"length": "m", "angle": "rad"},
        columns={
            "joints": list(meta.get("joint_names", [])),
            "position": ["x", "y", "z"] if points is not None else [],
            "orientation": ["R"] if points is not None and points.orientation is not None else [],
        },
    )
    if "blocks" in meta:
        report.blocks = {spec.block: len(b) for spec, b in zip(specs, blocks)}
    if model is not None:
        report.add_limit_check(check_joint_limits(q, model, joint_limits=joint_limits, source=src))
    return (blocks[0] if len(blocks) == 1 else blocks), report

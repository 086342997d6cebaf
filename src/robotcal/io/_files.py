"""Writing result files safely: whole or not at all.

Single files (:func:`write_text_atomic`, :func:`write_json_atomic`, :func:`write_npz_atomic`)
go through a temporary file in the same folder and a rename. A result *folder*
(:func:`write_folder`) is written as a unit:

1. an advisory lock (``fcntl.flock``) on ``.NAME.lock`` beside the folder, so that two runs
   into the same folder cannot mix their files (the second one is refused at once);
2. every file, and ``manifest.json`` with each file's size and SHA-256, into a temporary
   sibling folder ``.NAME.tmp-XXXX``, each file flushed and ``fsync``-ed;
3. the finished folder swapped with the old one in one step (``renameat2`` with
   ``RENAME_EXCHANGE`` on Linux; elsewhere two renames), the parent folder ``fsync``-ed, and
   the old contents deleted.

A kill at any moment leaves either the old complete folder or the new complete one (plus,
at worst, a stale ``.NAME.tmp-*`` sibling, which the next run removes). :func:`verify_folder`
checks a folder against its manifest, so a folder whose files do not belong together is
refused by whoever reads it.
"""

from __future__ import annotations

import ctypes
import errno
import hashlib
import io
import json
import os
import shutil
import sys
import tempfile
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from robotcal.core._errors import DataError, RobotcalError

MANIFEST = "manifest.json"
"""Name of the manifest file in a result folder."""
MANIFEST_FORMAT = "robotcal-result-manifest"


class OutputError(RobotcalError):
    """An output file or folder cannot be written (exists as a file, read-only, full disk, locked, ...)."""


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def publish(tmp: str | Path, path: str | Path) -> None:
    """Give a finished temporary file the usual permissions and rename it into place."""
    os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600 files
    os.replace(tmp, path)


def _oserror(path: Path, e: OSError, what: str = "write") -> OutputError:
    reason = e.strerror or str(e)
    if e.errno == errno.ENOSPC:
        reason = "no space left on the device"
    return OutputError(f"{path}: cannot {what} ({reason}); nothing was changed")


def write_bytes_atomic(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename.

    Raises
    ------
    OutputError
        ``path`` is a folder, or the file cannot be written (permissions, full disk); the old
        file, if any, is left as it was.
    """
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{path}: is a folder, not a file")
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        publish(tmp, path)
    except OSError as e:
        if tmp:
            Path(tmp).unlink(missing_ok=True)
        raise _oserror(path, e) from None
    except BaseException:
        if tmp:
            Path(tmp).unlink(missing_ok=True)
        raise
    return path


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` through a temporary file and a rename."""
    return write_bytes_atomic(path, text.encode("utf-8"))


def json_bytes(obj: Any) -> bytes:
    """``obj`` as indented JSON bytes; refuses NaN and infinity (they are not JSON)."""
    return (json.dumps(obj, indent=2, allow_nan=False) + "\n").encode("utf-8")


def write_json_atomic(path: str | Path, obj: Any) -> Path:
    """Write ``obj`` as indented JSON; refuses NaN and infinity (they are not JSON)."""
    return write_bytes_atomic(path, json_bytes(obj))


def npz_bytes(arrays: Mapping[str, Any]) -> bytes:
    """numpy arrays as the bytes of an ``.npz`` file (no pickles)."""
    import numpy as np

    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def write_npz_atomic(path: str | Path, arrays: dict[str, Any]) -> Path:
    """Write numpy arrays as ``.npz`` (no pickles) through a temporary file and a rename."""
    return write_bytes_atomic(path, npz_bytes(arrays))


# ----------------------------------------------------------------------------- result folders


def sha256(data: bytes) -> str:
    """Hex SHA-256 of ``data``."""
    return hashlib.sha256(data).hexdigest()


def _lock_path(folder: Path) -> Path:
    return folder.parent / f".{folder.name}.lock"


@contextmanager
def folder_lock(folder: str | Path) -> Iterator[Path]:
    """Hold the advisory lock of a result folder (``.NAME.lock`` beside it) for the block.

    Raises
    ------
    OutputError
        Another process holds the lock, or the lock file cannot be created.
    """
    folder = Path(os.path.abspath(folder))
    lock = _lock_path(folder)
    try:
        folder.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666)
    except OSError as e:
        raise _oserror(folder.parent, e, "create the lock file there") from None
    try:
        import fcntl

        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise OutputError(
                f"{folder}: another robotcal run is writing this folder (lock {lock.name} is held); "
                "wait for it to finish or choose another output folder"
            ) from None
        yield folder
    finally:
        os.close(fd)  # closing releases the lock


def holds_result(folder: str | Path) -> bool:
    """True when ``folder`` holds a robotcal result (a manifest or a ``result.json``)."""
    folder = Path(folder)
    return (folder / MANIFEST).exists() or (folder / "result.json").exists()


def check_output_folder(folder: str | Path, force: bool = False) -> None:
    """Refuse an output folder that cannot or must not be replaced.

    Parameters
    ----------
    folder : str or Path
    force : bool
        Replace a folder that holds a robotcal result already.

    Raises
    ------
    OutputError
        ``folder`` is an existing file; a read-only folder; a folder holding a result
        (without ``force``); a non-empty folder holding something else (never replaced).
    """
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise OutputError(f"{folder}: exists and is a file, not a folder")
    if not folder.is_dir():
        return
    mode = folder.stat().st_mode
    if not os.access(folder, os.W_OK | os.X_OK) or not mode & 0o222:
        raise OutputError(f"{folder}: the output folder is read-only (mode {mode & 0o777:04o})")
    if holds_result(folder):
        if not force:
            raise OutputError(f"{folder}: holds a result already; replace it with force=True")
    elif any(folder.iterdir()):
        raise OutputError(
            f"{folder}: is not empty and holds no robotcal result; only result folders are replaced: "
            "choose another output folder"
        )


def _clean_stale(folder: Path) -> None:
    """Remove temporary siblings left by killed runs (call with the lock held)."""
    names = os.listdir(folder.parent)  # not glob: the folder's name may hold [, * or ?
    for n in names:
        if n.startswith(f".{folder.name}.tmp-"):
            shutil.rmtree(folder.parent / n, ignore_errors=True)
    for p in (folder.parent / n for n in names if n.startswith(f".{folder.name}.old-")):
        if folder.exists():
            shutil.rmtree(p, ignore_errors=True)
        else:  # killed between the two renames of the fallback: the old result comes back
            os.rename(p, folder)


def _write_file(path: Path, data: bytes) -> None:
    with open(path, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically (Linux ``renameat2``); False where that is not available."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    if fn(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
        return False
    raise OSError(err, os.strerror(err), str(b))


def manifest_document(files: Mapping[str, bytes], **meta: Any) -> dict[str, Any]:
    """The manifest of a result folder: each file's size and SHA-256."""
    return {
        "format": MANIFEST_FORMAT,
        "version": 1,
        **meta,
        "files": {name: {"bytes": len(data), "sha256": sha256(data)} for name, data in files.items()},
    }


def write_folder(folder: str | Path, files: Mapping[str, bytes], *, force: bool = False, **meta: Any) -> Path:
    """Write a result folder as a unit, with ``manifest.json`` (see the module docstring).

    Parameters
    ----------
    folder : str or Path
        The result folder; replaced as a whole.
    files : mapping of file name to bytes
        The folder's files (plain names, no sub-folders).
    force : bool
        Replace a folder that holds a result already.
    **meta
        More entries of the manifest (JSON-serialisable).

    Returns
    -------
    Path
        ``folder``.

    Raises
    ------
    OutputError
        See :func:`check_output_folder` and :func:`folder_lock`; and any file-system failure
        (permissions, full disk), after which the old folder is left as it was.
    """
    folder = Path(folder)
    for name in files:
        if name == MANIFEST or "/" in name or name.startswith("."):
            raise ValueError(f"files: {name!r} is not a plain result file name")
    with folder_lock(folder) as target:
        try:
            _clean_stale(target)  # first: an old result set aside by a killed run comes back before the check
        except OSError as e:
            raise _oserror(folder, e, "clean up after an earlier run") from None
        check_output_folder(target, force)
        tmp: Path | None = None
        try:
            tmp = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{target.name}.tmp-"))
            for name, data in files.items():
                _write_file(tmp / name, data)
            _write_file(tmp / MANIFEST, json_bytes(manifest_document(files, **meta)))
            os.chmod(tmp, 0o777 & ~_umask())  # mkdtemp makes 0700 folders
            _fsync_dir(tmp)
            if target.exists():
                if _exchange(tmp, target):  # tmp now holds the old folder
                    _fsync_dir(target.parent)
                else:
                    old = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{target.name}.old-"))
                    os.rmdir(old)
                    os.rename(target, old)
                    os.rename(tmp, target)
                    _fsync_dir(target.parent)
                    tmp = old
                shutil.rmtree(tmp, ignore_errors=True)
            else:
                os.rename(tmp, target)
                _fsync_dir(target.parent)
            tmp = None
        except OSError as e:
            raise _oserror(folder, e, "write the result folder") from None
        finally:
            if tmp is not None:
                shutil.rmtree(tmp, ignore_errors=True)
    return folder


def verify_folder(folder: str | Path) -> dict[str, Any]:
    """Check a result folder against its manifest and return the manifest (see :func:`read_folder`)."""
    return read_folder(folder)[0]


def read_folder(folder: str | Path) -> tuple[dict[str, Any], dict[str, bytes]]:
    """The manifest of a result folder and the bytes of every file it lists, each checked.

    Parse what is returned, not the files again: these are the bytes that matched.

    Raises
    ------
    DataError
        No folder, no readable manifest, or a listed file that is missing or whose size or
        SHA-256 differs: the folder is not one complete result.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise DataError(f"{folder}: no such result folder (write_bundle() or the identify command writes one)")
    mpath = folder / MANIFEST
    try:
        doc = json.loads(mpath.read_text(encoding="utf-8"))
    except FileNotFoundError:
        what = (
            "a result.json but no manifest.json"
            if (folder / "result.json").exists()
            else "no result.json and no manifest.json"
        )
        raise DataError(
            f"{folder}: {what}: not a complete robotcal result (write_bundle() or the identify command writes one)"
        ) from None
    except (OSError, ValueError) as e:
        raise DataError(f"{mpath}: not readable ({e})") from None
    if not isinstance(doc, dict) or doc.get("format") != MANIFEST_FORMAT or not isinstance(doc.get("files"), dict):
        raise DataError(f"{mpath}: not a robotcal result manifest")
    contents: dict[str, bytes] = {}
    for name, entry in doc["files"].items():
        p = folder / name
        try:
            data = p.read_bytes()
        except FileNotFoundError:
            raise DataError(
                f"{folder}: {name} is listed in the manifest but missing: not one complete result"
            ) from None
        except OSError as e:
            raise DataError(f"{p}: not readable ({e.strerror})") from None
        if len(data) != entry.get("bytes") or sha256(data) != entry.get("sha256"):
            raise DataError(
                f"{folder}: {name} does not match its manifest entry (size or SHA-256 differs): "
                "the folder's files do not belong to one result"
            )
        contents[name] = data
    return doc, contents

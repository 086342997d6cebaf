"""Writing result files safely: whole or not at all, and never over a file robotcal did not write.

Single files (:func:`write_text_atomic`, :func:`write_json_atomic`, :func:`write_npz_atomic`)
go through a temporary file in the same folder and a rename. A result *folder*
(:func:`write_folder`) is written as a unit:

1. the output is checked before any work (:func:`check_output_folder`,
   :func:`check_output_file`): it can be made and written, it is not below a file or a
   dangling link, and an existing folder is robotcal's own (a valid manifest that lists every
   file in it, besides a ``report.html`` and ``validation.json`` robotcal wrote); anything
   else is refused, with or without ``force``;
2. an advisory lock (``fcntl.flock`` on ``.NAME.lock`` beside the folder, removed at the end),
   so that two runs into the same folder cannot mix their files (the second one is refused at
   once); the command line holds it for the whole command, the library takes it again inside;
3. every file, and ``manifest.json`` with each file's size and SHA-256, into a temporary
   sibling folder ``.NAME.tmp-XXXX``, each file flushed and ``fsync``-ed;
4. the finished folder swapped with the old one in one step (``renameat2`` with
   ``RENAME_EXCHANGE`` on Linux; elsewhere two renames), the parent folder ``fsync``-ed, and
   the old result's files deleted (only those).

A kill at any moment leaves either the old complete folder or the new complete one (plus,
at worst, a stale ``.NAME.tmp-*`` sibling and the lock file, which the next run removes with a
note). :func:`read_folder` reads a folder as untrusted input (bounded reads, regular files
only, plain names, the manifest's schema) and checks it against its manifest, so a folder
whose files do not belong together is refused by whoever reads it.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import hashlib
import io
import json
import os
import re
import shutil
import stat
import sys
import tempfile
import threading
import warnings
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from robotcal.core import DataError, RobotcalError, RobotcalWarning, current_limits, open_regular, read_all, short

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
        os.close(fd)
        _write_file(Path(tmp), data)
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

MAX_MANIFEST_BYTES = 2**20
"""Largest ``manifest.json`` read, bytes (a real one is about 1 KB)."""
DERIVED_FILES = {"report.html": "robotcal report", "validation.json": "robotcal validate"}
"""Files that robotcal writes into a result folder after it (not in the manifest), and who writes them."""
_SHA_RE = re.compile(r"[0-9a-f]{64}")
_local = threading.local()  # .held: the lock files this thread holds, and how often (folder_lock is re-entrant)


def sha256(data: bytes) -> str:
    """Hex SHA-256 of ``data``."""
    return hashlib.sha256(data).hexdigest()


def _lock_path(folder: Path) -> Path:
    return folder.parent / f".{folder.name}.lock"


def resolve_output(path: str | Path) -> Path:
    """The absolute output path: a link to an existing folder or file is followed (the link stays).

    Raises
    ------
    OutputError
        ``path`` is a dangling link (a link to nothing), or a link loop.
    """
    p = Path(os.path.abspath(path))
    if p.is_symlink():
        try:
            real = Path(os.path.realpath(p, strict=True))
        except (OSError, RuntimeError):
            raise OutputError(
                f"{path}: is a dangling link (to {os.readlink(p)}, which does not exist); remove the link or choose "
                "another output"
            ) from None
        return real
    return p


def _check_creatable(path: str | Path) -> None:
    """Refuse an output path that cannot be made: below a file, below a dangling link, in a read-only folder."""
    path = resolve_output(path) if Path(path).is_symlink() else Path(path)
    parent = path.parent
    while not os.path.lexists(parent):
        parent = parent.parent
    if parent.is_symlink() and not parent.exists():
        raise OutputError(f"{path}: cannot be made: {parent} is a dangling link")
    if not parent.is_dir():
        raise OutputError(f"{path}: cannot be made: {parent} is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK) or not parent.stat().st_mode & 0o222:
        raise OutputError(f"{path}: cannot be written: the folder {parent} is read-only")


def check_output_file(path: str | Path) -> Path:
    """Refuse an output file that cannot be written, before any work is done; returns its absolute path.

    Raises
    ------
    OutputError
        ``path`` is a folder, a dangling link, below a file, or in a read-only folder.
    """
    p = resolve_output(path)
    if p.is_dir():
        raise OutputError(f"{path}: is a folder, not a file")
    _check_creatable(path)
    return p


def check_derived_file(folder: str | Path, name: str) -> Path:
    """Refuse to write ``folder/name`` (``report.html``, ``validation.json``) over a file robotcal did not write.

    Returns
    -------
    Path
        The absolute path to write.

    Raises
    ------
    OutputError
        As :func:`check_output_file`, or the file exists and is not one robotcal wrote (it lacks
        the SHA-256 of the result it was made from).
    """
    p = check_output_file(Path(folder) / name)
    if os.path.lexists(p) and not _derived(p.parent, p.name):
        raise OutputError(
            f"{Path(folder) / name}: exists and robotcal did not write it; it is never replaced: move it out of "
            "the folder first"
        )
    return p


def _derived(folder: Path, name: str) -> bool:
    """Whether ``folder/name`` is a report or validation that robotcal wrote (its mark is inside)."""
    p = folder / name
    if name not in DERIVED_FILES or p.is_symlink() or not p.is_file():
        return False
    try:
        with open(p, "rb") as f:
            head = f.read(4096)
    except OSError:
        return False
    mark = b'<meta name="robotcal-result-sha256"' if name == "report.html" else b'"result_sha256"'
    return mark in head


def _check_contents(folder: Path, force: bool, shown: str | Path) -> None:
    """Refuse an existing folder that is not robotcal's own result, or (without ``force``) is one."""
    names = sorted(os.listdir(folder))
    if not names:
        return
    try:
        manifest = read_folder(folder)[0]
    except DataError as e:
        if MANIFEST in names or "result.json" in names:
            raise OutputError(
                f"{shown}: is not a complete robotcal result ({e}); it is never replaced: move out what you want "
                "to keep and delete it yourself, or choose another output folder"
            ) from None
        raise OutputError(
            f"{shown}: is not empty and holds no robotcal result ({_listing(names)}); only result folders are "
            "replaced: choose another output folder"
        ) from None
    own = {MANIFEST, *manifest["files"]}
    foreign = [n for n in names if n not in own and not _derived(folder, n) and not _stale_file(n)]
    if foreign:
        raise OutputError(
            f"{shown}: holds {_listing(foreign)}, which robotcal did not write; a folder with other files is never "
            "replaced, not even with force=True: move them out of the folder, or choose another output folder"
        )
    if not force:
        raise OutputError(f"{shown}: holds a result already; pass force=True to replace it")


def _stale_file(name: str) -> bool:
    """A temporary file of a killed ``report`` or ``validate`` (removed under the lock, see :func:`_clean_stale`)."""
    return any(name.startswith(f".{d}.") and name.endswith(".tmp") for d in DERIVED_FILES)


def _listing(names: list[str], n: int = 5) -> str:
    shown = ", ".join(names[:n])
    return shown + (f" and {len(names) - n} more" if len(names) > n else "")


def holds_result(folder: str | Path) -> bool:
    """True when ``folder`` holds a robotcal result (a manifest or a ``result.json``)."""
    folder = Path(folder)
    return (folder / MANIFEST).exists() or (folder / "result.json").exists()


def check_output_folder(folder: str | Path, force: bool = False) -> Path:
    """Refuse an output folder that cannot or must not be replaced; returns the folder to write.

    Call it before any expensive work: :func:`write_folder` checks again under its lock.

    Parameters
    ----------
    folder : str or Path
    force : bool
        Replace a folder that holds a robotcal result already.

    Returns
    -------
    Path
        The absolute folder (a link to a folder followed: the folder it names is replaced).

    Raises
    ------
    OutputError
        ``folder`` is an existing file or a dangling link; it is below a file or cannot be made;
        it or its parent is read-only; it holds a result (without ``force``); it holds any
        file that robotcal did not write (never replaced, with or without ``force``). A folder
        is robotcal's when its manifest is valid and lists every file in it (besides the
        ``report.html`` and ``validation.json`` written for it).
    """
    target = resolve_output(folder)
    if target.exists() and not target.is_dir():
        raise OutputError(f"{folder}: exists and is a file, not a folder")
    _check_creatable(folder)
    if not target.is_dir():
        return target
    mode = target.stat().st_mode
    if not os.access(target, os.W_OK | os.X_OK) or not mode & 0o222:
        raise OutputError(f"{folder}: the output folder is read-only (mode {mode & 0o777:04o})")
    _check_contents(target, force, folder)
    return target


def _acquire(lock: Path) -> int:
    """An open descriptor holding ``flock`` on ``lock`` (retried when another run removed the file meanwhile)."""
    import fcntl

    for _ in range(100):
        fd = os.open(lock, os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0), 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise
        try:
            same = os.path.samestat(os.fstat(fd), os.stat(lock, follow_symlinks=False))
        except FileNotFoundError:
            same = False
        if same:
            return fd
        os.close(fd)  # the run before removed the file after we opened it: take the new one
    raise OSError(errno.EAGAIN, "the lock file keeps changing", str(lock))


def _take_lock(folder: str | Path, target: Path, lock: Path, shown: Path) -> tuple[int, list[Path]]:
    """Take the lock of a result folder (the lock file's descriptor), and the parent folders made for it."""
    _check_creatable(folder)
    made = [p for p in [target.parent, *target.parent.parents] if not p.exists()]
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd = _acquire(lock)
    except BlockingIOError:
        raise OutputError(
            f"{folder}: another robotcal run is writing this folder (lock {shown} is held); "
            "wait for it to finish or choose another output folder"
        ) from None
    except OSError as e:
        raise _oserror(Path(folder).parent, e, "create the lock file there") from None
    return fd, made


@contextmanager
def folder_lock(folder: str | Path) -> Iterator[Path]:
    """Hold the advisory lock of a result folder (``.NAME.lock`` beside it) for the block.

    The lock file is removed when the block ends (a process killed meanwhile leaves it, and the
    kernel releases its lock: the next run takes it). Re-entrant within a thread (the command
    line holds it for a whole command, and the library's writes inside take it again); another
    thread or process is refused. On taking the lock, temporary siblings left by a killed run are
    removed, with a :class:`~robotcal.core._errors.RobotcalWarning` naming them.

    Yields
    ------
    Path
        The absolute folder (a link to a folder followed).

    Raises
    ------
    OutputError
        Another process holds the lock (naming it), or the lock file cannot be created.
    """
    target = resolve_output(folder)
    lock = _lock_path(target)
    shown = lock if Path(folder).is_symlink() else Path(folder).parent / lock.name
    key = str(lock)
    _held: dict[str, int] = _local.__dict__.setdefault("held", {})
    if _held.get(key):
        _held[key] += 1
        try:
            yield target
        finally:
            _held[key] -= 1
        return
    fd, made = _take_lock(folder, target, lock, shown)
    _held[key] = 1
    try:
        try:
            notes = _clean_stale(target)
        except OSError as e:
            raise _oserror(target, e, "clean up after an earlier run") from None
        for note in notes:
            warnings.warn(note, RobotcalWarning, stacklevel=3)
        yield target
    finally:
        del _held[key]
        with contextlib.suppress(OSError):
            os.unlink(lock)  # while still holding it: a run that opened it meanwhile retries
        os.close(fd)
        if not target.exists():  # nothing written: the folders this run made go again
            for p in made:
                with contextlib.suppress(OSError):
                    p.rmdir()


def _rm(p: Path) -> None:
    if p.is_symlink() or not p.is_dir():
        p.unlink(missing_ok=True)
    else:
        shutil.rmtree(p)


def _clean_stale(folder: Path) -> list[str]:
    """Remove temporary siblings left by killed runs (call with the lock held); what was done, for notes."""
    notes: list[str] = []
    try:
        names = os.listdir(folder.parent)  # not glob: the folder's name may hold [, * or ?
    except FileNotFoundError:
        return notes
    for n in names:
        if n.startswith(f".{folder.name}.tmp-"):
            _rm(folder.parent / n)
            notes.append(f"removed {folder.parent / n}, a temporary folder left by an interrupted robotcal run")
        elif n.startswith(f".{folder.name}.") and n.endswith(".tmp"):  # of write_bytes_atomic: an output file
            _rm(folder.parent / n)
            notes.append(f"removed {folder.parent / n}, a temporary file left by an interrupted robotcal run")
    for p in (folder.parent / n for n in names if n.startswith(f".{folder.name}.old-")):
        if folder.exists():
            _rm(p)
            notes.append(f"removed {p}, an old result left by an interrupted robotcal run")
        else:  # killed between the two renames of the fallback: the old result comes back
            os.rename(p, folder)
            notes.append(f"restored {folder} from {p.name}, set aside by an interrupted robotcal run")
    if folder.is_dir() and not folder.is_symlink():  # single files written into the folder (report, validation)
        for n in os.listdir(folder):
            if _stale_file(n):
                _rm(folder / n)
                notes.append(f"removed {folder / n}, a temporary file left by an interrupted robotcal run")
    return notes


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


def _remove_old(old: Path, target: Path) -> None:
    """Delete an old result set aside by the swap: only robotcal's files; anything else is kept beside it."""
    try:
        listed = set(json.loads((old / MANIFEST).read_bytes()).get("files", {}))
    except (OSError, ValueError, AttributeError):
        listed = set()
    for n in os.listdir(old):
        if n in listed or n == MANIFEST or _derived(old, n):
            (old / n).unlink()
    try:
        old.rmdir()
    except OSError:  # a file appeared while the new result was written: never deleted
        kept = Path(tempfile.mkdtemp(dir=target.parent, prefix=f"{target.name}.kept-"))
        os.rmdir(kept)
        os.rename(old, kept)
        warnings.warn(f"kept {kept}: files put into {target} while it was written", RobotcalWarning, stacklevel=4)


def _swap_in(tmp: Path, target: Path) -> None:
    """Put the finished folder ``tmp`` at ``target``, the old one (if any) deleted."""
    if not target.exists():
        os.rename(tmp, target)
        _fsync_dir(target.parent)
        return
    if _exchange(tmp, target):  # tmp now holds the old folder
        old = tmp
    else:
        old = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{target.name}.old-"))
        os.rmdir(old)
        os.rename(target, old)
        os.rename(tmp, target)
    # the new result is in place: what follows only makes it durable and tidies up, and never undoes it
    try:
        _fsync_dir(target.parent)
    except OSError as e:
        warnings.warn(
            f"{target}: the new result is in place, but its folder could not be synced to disk "
            f"({e.strerror or e}): a power loss now may bring the old one back",
            RobotcalWarning,
            stacklevel=3,
        )
    try:
        _remove_old(old, target)
    except OSError as e:
        warnings.warn(
            f"{target}: the new result is in place, but {old} could not be removed ({e.strerror or e}); the next "
            "run into this folder removes it",
            RobotcalWarning,
            stacklevel=3,
        )


def write_folder(folder: str | Path, files: Mapping[str, bytes], *, force: bool = False, **meta: Any) -> Path:
    """Write a result folder as a unit, with ``manifest.json`` (see the module docstring).

    Parameters
    ----------
    folder : str or Path
        The result folder; replaced as a whole. A link to a folder is followed (the folder it
        names is replaced, the link stays).
    files : mapping of file name to bytes
        The folder's files (plain names, no sub-folders).
    force : bool
        Replace a folder that holds a robotcal result already (and nothing else).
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
        if name == MANIFEST or name in DERIVED_FILES or plain_name_problem(name):
            raise ValueError(f"files: {name!r} is not a plain result file name")
    check_output_folder(folder, force)
    with folder_lock(folder) as target:
        check_output_folder(target, force)  # again, under the lock
        tmp: Path | None = None
        try:
            tmp = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{target.name}.tmp-"))
            for name, data in files.items():
                _write_file(tmp / name, data)
            _write_file(tmp / MANIFEST, json_bytes(manifest_document(files, **meta)))
            os.chmod(tmp, 0o777 & ~_umask())  # mkdtemp makes 0700 folders
            _fsync_dir(tmp)
            _swap_in(tmp, target)
            tmp = None
        except OSError as e:
            raise _oserror(folder, e, "write the result folder") from None
        finally:
            if tmp is not None:
                shutil.rmtree(tmp, ignore_errors=True)
    return folder


# ----------------------------------------------------------------------------- reading a result folder


def plain_name_problem(name: Any) -> str | None:
    """Why ``name`` is not a plain file name inside a folder (None when it is one)."""
    if not isinstance(name, str) or not name:
        return f"{short(name)} is not a file name"
    if name in (".", "..") or "/" in name or "\\" in name or "\0" in name or name.startswith("."):
        return f"{short(name)} is not a plain file name inside the folder (no path, no '..', no hidden name)"
    if len(name.encode("utf-8", "surrogateescape")) > 255:
        return f"{short(name)} is longer than a file name can be"
    return None


def strict_json(data: bytes, path: Path) -> Any:
    """JSON of an untrusted file: UTF-8, no duplicate keys, no NaN or infinity."""

    def pairs(items: list[tuple[str, Any]]) -> dict[str, Any]:
        d: dict[str, Any] = {}
        for k, v in items:
            if k in d:
                raise ValueError(f"key {short(k)} appears twice")
            d[k] = v
        return d

    def constant(c: str) -> Any:
        raise ValueError(f"{c} is not a JSON number")

    try:
        return json.loads(data.decode("utf-8"), object_pairs_hook=pairs, parse_constant=constant)
    except UnicodeDecodeError as e:
        raise DataError(f"{path}: not UTF-8 (byte {e.start})") from None
    except RecursionError:
        raise DataError(f"{path}: not valid JSON (nested too deeply)") from None
    except ValueError as e:
        raise DataError(f"{path}: not valid JSON ({' '.join(str(e).split())[:200]})") from None


def read_member(folder: str | Path, name: str, max_bytes: int, what: str = "result file") -> bytes | None:
    """The bytes of ``folder/name``, read as untrusted input; None when there is no such file.

    A link (even to a file inside the folder), a directory, a FIFO, a device or a file larger
    than ``max_bytes`` is refused before anything is read.

    Raises
    ------
    DataError
        Naming the file and what is wrong.
    """
    p = Path(folder) / name
    try:
        st = os.lstat(p)
    except FileNotFoundError:
        return None
    except OSError as e:
        raise DataError(f"{p}: cannot read the {what} ({e.strerror})") from None
    if stat.S_ISLNK(st.st_mode):
        raise DataError(f"{p}: is a symbolic link; a result folder holds regular files only (refused)")
    with open_regular(p, what, max_bytes, error=DataError, limit_name="max_data_bytes", follow=False) as f:
        return read_all(f, p, what, max_bytes, error=DataError, limit_name="max_data_bytes")


def _manifest_problem(doc: Any, cap: int) -> str | None:
    """What is wrong with a parsed manifest (None when it is a valid one)."""
    if not isinstance(doc, dict) or doc.get("format") != MANIFEST_FORMAT:
        return f'not a robotcal result manifest (no "format": "{MANIFEST_FORMAT}")'
    if doc.get("version") != 1:
        return f"manifest version {short(doc.get('version'))} is not 1"
    files = doc.get("files")
    if not isinstance(files, dict) or not files:
        return '"files" is not a non-empty object of file names'
    for name, entry in files.items():
        why = plain_name_problem(name) or ("is the manifest itself" if name == MANIFEST else None)
        if why:
            return f"entry {short(name)}: {why.removeprefix(short(name) + ' ')}"
        if not isinstance(entry, dict) or set(entry) != {"bytes", "sha256"}:
            return f'entry {name}: not an object with "bytes" and "sha256"'
        size, digest = entry["bytes"], entry["sha256"]
        if isinstance(size, bool) or not isinstance(size, int) or not 0 <= size <= cap:
            return f'entry {name}: "bytes" {short(size)} is not a size from 0 to the limit of {cap} bytes'
        if not isinstance(digest, str) or not _SHA_RE.fullmatch(digest):
            return f'entry {name}: "sha256" {short(digest)} is not 64 lowercase hex digits'
    return None


def verify_folder(folder: str | Path) -> dict[str, Any]:
    """Check a result folder against its manifest and return the manifest (see :func:`read_folder`)."""
    return read_folder(folder)[0]


def read_folder(folder: str | Path) -> tuple[dict[str, Any], dict[str, bytes]]:
    """The manifest of a result folder and the bytes of every file it lists, each checked.

    The folder is untrusted input: the manifest and every file go through the bounded reader
    (regular files only, no links, the ``max_data_bytes`` limit), the manifest's schema is
    checked (plain names inside the folder, sizes, SHA-256 digests), and each file must match
    its entry. Parse what is returned, not the files again: these are the bytes that matched.

    Raises
    ------
    DataError
        One line naming the file and what is wrong: no folder, no or a malformed manifest, a
        listed file that is missing, not a regular file, too large, or whose size or SHA-256
        differs.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise DataError(f"{folder}: no such result folder (write_bundle() or the identify command writes one)")
    mpath = folder / MANIFEST
    raw = read_member(folder, MANIFEST, MAX_MANIFEST_BYTES, "result manifest")
    if raw is None:
        what = " (a result.json is there)" if os.path.lexists(folder / "result.json") else " (no result.json either)"
        raise DataError(
            f"{folder}: manifest.json is missing{what}: not a complete robotcal result (write_bundle() or the "
            "identify command writes one)"
        )
    doc = strict_json(raw, mpath)
    cap = current_limits().max_data_bytes
    why = _manifest_problem(doc, cap)
    if why:
        raise DataError(f"{mpath}: {why}")
    contents: dict[str, bytes] = {}
    for name, entry in doc["files"].items():
        p = folder / name
        if os.path.isfile(p) and not os.path.islink(p) and os.path.getsize(p) != entry["bytes"]:
            data: bytes | None = b""  # a size that differs: refused without reading it
        else:
            data = read_member(folder, name, cap)
        if data is None:
            raise DataError(f"{folder}: {name} is missing (the manifest lists it): not one complete result")
        if len(data) != entry["bytes"] or sha256(data) != entry["sha256"]:
            raise DataError(
                f"{folder}: {name} does not match its manifest entry (size or SHA-256 differs): "
                "the folder's files do not belong to one result"
            )
        contents[name] = data
    return doc, contents

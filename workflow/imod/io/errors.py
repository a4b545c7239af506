"""Errors of artefact input/output that say what is wrong, with which file, and how to cure it.

``ArtefactError``       an artefact read back is corrupt, truncated, of the wrong kind or lacks what a stage needs;
                        the message names the file, the problem, the rule that makes the file and the cure.
``ArtefactWriteError``  an artefact could not be written (disk full, quota, permission, read-only file system);
                        an ``OSError`` with the errno kept, the message names the destination and the cause.
"""

from __future__ import annotations

import errno as _errno
import os
import shutil
import stat
from pathlib import Path

__all__ = ["ArtefactError", "ArtefactWriteError", "file_kind", "write_error"]


#: leading bytes -> what the file is (for "not a netCDF/FITS file (a PNG image, ...)")
SIGNATURES = {b"\x89HDF\r\n\x1a\n": "a netCDF-4/HDF5 file", b"CDF\x01": "a classic netCDF file",
              b"CDF\x02": "a classic netCDF file", b"SIMPLE  =": "a FITS file", b"\x89PNG": "a PNG image",
              b"%PDF": "a PDF document", b"PK\x03\x04": "a ZIP archive", b"\x1f\x8b": "a gzip file",
              b"%%MatrixMarket": "a Matrix Market file", b"version https://git-lfs": "a Git LFS pointer",
              b"{": "a JSON document", b"<": "an HTML/XML page"}


def file_kind(path: str | os.PathLike) -> str | None:
    """What a file is from its first bytes (``"a PNG image"``, ``"a FITS file"``, ...), or None if not recognised.

    Parameters
    ----------
    path : str or path-like
        The file.

    Returns
    -------
    str or None
        A noun phrase from :data:`SIGNATURES`; ``"an empty file"`` for 0 bytes.
    """
    with open(path, "rb") as fh:
        head = fh.read(64)
    if not head:
        return "an empty file"
    return next((kind for sig, kind in SIGNATURES.items() if head.lstrip().startswith(sig)), None)


class ArtefactError(ValueError):
    """An artefact read back does not hold what it should (corrupt, truncated, wrong kind, variable missing).

    Parameters
    ----------
    path : str or path-like or None
        The file read (None: a dataset built in memory, no file to name or remake).
    problem : str
        What is wrong, with the value seen and what was expected.
    """

    def __init__(self, path: str | os.PathLike | None, problem: str):
        from imod.io.producers import cure

        self.path = Path(path) if path is not None else None
        self.problem = problem
        if self.path is None:
            self.rule, self.cure = None, ""
            super().__init__(f"in-memory dataset: {problem}")
        else:
            self.rule, self.cure = cure(self.path)
            super().__init__(f"{self.path}: {problem}. {self.cure}")


class ArtefactWriteError(OSError):
    """Writing an artefact failed for a reason of the file system; ``errno`` and ``filename`` are kept.

    Parameters
    ----------
    code : int
        The errno (``ENOSPC``, ``EDQUOT``, ``EACCES``, ``EPERM``, ``EROFS``).
    message : str
        The full message (destination, cause, free space or permissions).
    path : str or path-like
        The destination file.
    """

    def __init__(self, code: int, message: str, path: str | os.PathLike):
        super().__init__(code, message, str(path))
        self.message = message

    def __str__(self) -> str:
        return self.message


#: errnos that a writer translates into an :class:`ArtefactWriteError`
WRITE_ERRNOS = frozenset({_errno.ENOSPC, _errno.EDQUOT, _errno.EACCES, _errno.EPERM, _errno.EROFS})


def _mount_point(path: Path) -> Path:
    p = path.resolve()
    while not p.exists() and p != p.parent:
        p = p.parent
    while not os.path.ismount(p) and p != p.parent:
        p = p.parent
    return p


def _existing_dir(path: Path) -> Path:
    d = path.parent
    while not d.exists() and d != d.parent:
        d = d.parent
    return d


def _free_bytes(path: Path) -> int | None:
    try:
        return shutil.disk_usage(_existing_dir(path)).free
    except OSError:
        return None


def _fmt_bytes(n: int) -> str:
    for unit in ("bytes", "KiB", "MiB", "GiB", "TiB"):
        if n < 1024 or unit == "TiB":
            return f"{n} {unit}" if unit == "bytes" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n} bytes"  # pragma: no cover


def _space_message(path: Path, what: str) -> str:
    free = _free_bytes(path)
    room = f"{_fmt_bytes(free)} free" if free is not None else "free space unknown"
    return (f"cannot write {path}: {what}: {room} on {_mount_point(path)}; free space there (or point "
            f"--directory at a larger file system) and rerun")


def _permission_message(path: Path, what: str) -> str:
    d = _existing_dir(path)
    try:
        st = d.stat()
        mode = f"{stat.filemode(st.st_mode)} owner uid {st.st_uid}, you are uid {os.geteuid()}"
    except OSError:
        mode = "not readable"
    return f"cannot write {path}: {what}: directory {d} is {mode}; make it writable or run elsewhere"


#: a netCDF/HDF5 write failure with this little room left is taken as a full disk
LOW_SPACE_BYTES = 16 * 1024 * 1024


def write_error(path: str | os.PathLike, exc: BaseException) -> ArtefactWriteError | None:
    """The :class:`ArtefactWriteError` that explains ``exc`` raised while writing ``path``, or None.

    An ``OSError`` with errno ``ENOSPC``/``EDQUOT``/``EACCES``/``EPERM``/``EROFS`` is translated; so is netCDF4's
    ``RuntimeError: NetCDF: HDF error`` (which hides the errno) when the file system has less than
    :data:`LOW_SPACE_BYTES` free, or its directory is not writable.

    Parameters
    ----------
    path : str or path-like
        The destination being written.
    exc : BaseException
        The exception raised by the writer.

    Returns
    -------
    ArtefactWriteError or None
        The translated error (raise it ``from exc``); None when ``exc`` is not a file-system failure.
    """
    if isinstance(exc, ArtefactWriteError):
        return None
    path = Path(path)
    code = exc.errno if isinstance(exc, OSError) else None
    if code is None and isinstance(exc, RuntimeError) and ("HDF error" in str(exc) or "NetCDF" in str(exc)):
        free = _free_bytes(path)
        if free is not None and free < LOW_SPACE_BYTES:
            code = _errno.ENOSPC
        elif not os.access(_existing_dir(path), os.W_OK):
            code = _errno.EACCES
    if code not in WRITE_ERRNOS:
        return None
    if code == _errno.ENOSPC:
        msg = _space_message(path, "no space left on device")
    elif code == _errno.EDQUOT:
        msg = _space_message(path, "disk quota exceeded")
    elif code == _errno.EROFS:
        msg = f"cannot write {path}: read-only file system {_mount_point(path)}; run with --directory elsewhere"
    else:
        msg = _permission_message(path, "permission denied")
    return ArtefactWriteError(code, f"{msg} ({type(exc).__name__}: {exc})", path)

"""Writing a file so that it is either wholly there or not at all, and never through a planted link.

The data go to a temporary file beside the target made by :func:`tempfile.mkstemp` (created with
O_CREAT | O_EXCL under an unpredictable name, so no symlink or existing file is followed), are
flushed to disk, and the temporary is renamed over the target with :func:`os.replace` (which
replaces a link named like the target rather than writing through it). On any error the temporary
is removed. The result is readable by everyone and writable by its owner (0644).
"""

from __future__ import annotations

import contextlib
import os
import re
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

from goniorig.errors import UsageError, WriteError

_UNSAFE = re.compile(r"[^A-Za-z0-9._-]")


def file_stem(name: str) -> str:
    """A run id (or any stored name) made safe as part of a file name: characters other than letters,
    digits, ``.``, ``_`` and ``-`` become ``_``, and no leading dot, so a crafted id (``../x``,
    ``a/b``) cannot put a file outside the folder asked for, nor hide it."""
    return _UNSAFE.sub("_", name).lstrip(".") or "_"


def umask() -> int:
    """The process's file-creation mask (read by setting it, and setting it back at once)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def remove_orphans(path: Path) -> None:
    """Remove the temporary files of writes to ``path`` whose writer process no longer exists."""
    try:
        names = os.listdir(path.parent)
    except OSError:
        return
    head = f".{path.name}."
    for name in names:
        if not (name.startswith(head) and name.endswith(".tmp")):
            continue
        pid = name[len(head) :].split(".", 1)[0]
        if not pid.isdigit() or _alive(int(pid)):
            continue
        with contextlib.suppress(OSError):
            os.unlink(path.parent / name)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True  # another user's process: not ours to judge
    return True


def write_atomic(path: str | Path, data: bytes | Callable[[BinaryIO], None]) -> None:
    """Write ``data`` (bytes, or a function writing to a binary file) to ``path`` atomically.

    The temporary file is ``.NAME.PID.XXXX.tmp`` beside it; those a killed writer left (its process
    gone) are removed first, so SIGKILLs do not pile hidden files up."""
    path = Path(path)
    remove_orphans(path)
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.{os.getpid()}.", suffix=".tmp")
    except OSError as exc:
        raise WriteError(f"{path}: cannot write: {exc.strerror or exc}") from None
    try:
        with os.fdopen(fd, "wb") as f:
            if callable(data):
                data(f)
            else:
                f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o666 & ~umask())  # as a plain open() would make it (mkstemp's is 0600)
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        if isinstance(exc, OSError) and exc.errno is not None:  # a full disk, a lost permission
            raise WriteError(f"{path}: cannot write: {exc.strerror or exc}; nothing was left in its place") from None
        raise


#: folders whose files are the kernel's or devices, never a place for an export
_SYSTEM = ("/proc", "/sys", "/dev")
#: … except the one folder under /dev that holds ordinary files: POSIX shared memory, a tmpfs any
#: user may write (the test suite keeps its files there, where each store commit's fsync is free)
_FILES_UNDER_SYSTEM = ("/dev/shm",)


def check_destination(path: str | Path, folder: bool = False) -> Path:
    """UsageError unless ``path`` can be written, checked before any work: a file (or, with
    ``folder``, a folder that exists or can be made) whose parent folder exists and is writable, not a
    directory (or, for a folder, not a file), not under /proc, /sys or /dev. An existing regular file
    is replaced atomically; anything else there is refused. /dev/shm, a tmpfs of ordinary files, may
    be written."""
    p = Path(path)
    text = str(p)
    if len(text) > 4096 or any(len(part) > 255 for part in p.parts):
        raise UsageError(f"{text[:80]}…: path too long")
    real = os.path.realpath(p)

    def under(folder: str) -> bool:
        return real == folder or real.startswith(folder + "/")

    if any(map(under, _SYSTEM)) and not any(map(under, _FILES_UNDER_SYSTEM)):
        raise UsageError(f"{p}: a system folder ({real.split('/')[1]}), not a place to write")
    if folder:
        if p.exists() and not p.is_dir():
            raise UsageError(f"{p}: exists and is not a folder")
        probe = p if p.exists() else next((a for a in p.absolute().parents if a.exists()), Path("/"))
        if not probe.is_dir() or not os.access(probe, os.W_OK | os.X_OK):
            raise UsageError(f"{p}: cannot write there ({probe} is not a writable folder)")
        return p
    if p.is_dir():
        raise UsageError(f"{p}: is a directory; name a file")
    if p.exists() and not p.is_file():
        raise UsageError(f"{p}: exists and is not a regular file; refusing to replace it")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise UsageError(f"{p}: the folder {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise UsageError(f"{p}: the folder {parent} is not writable")
    return p

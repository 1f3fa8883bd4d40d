"""One process per serial port: an advisory lock (``flock``) held while the port is open.

The lock is a file named after the port's real path (symlinks such as ``/dev/serial/by-id/…``
resolved) in the temporary folder, not the device itself: drivers that open their port with
pyserial's ``exclusive=True`` (pymodbus does) take ``flock`` on the device, which a lock of ours on
it would block. A port that is not a path (Modbus TCP ``HOST:PORT``) has nothing to lock. The lock
is the kernel's: it goes with the process, so a killed scan never leaves a port locked.
"""

from __future__ import annotations

import fcntl
import os
import tempfile

from goniorig.errors import UsageError


def lock_path(port: str) -> str:
    real = os.path.realpath(port)
    return os.path.join(tempfile.gettempdir(), "goniorig-port" + real.replace("/", "_") + ".lock")


class PortLock:
    """The lock on one port; :meth:`acquire` raises UsageError naming a port already in use.

    The lock file is opened without following a link (one planted at its name is refused, naming
    it), made by this user only (0600), and removed again on release while still held; an acquirer
    that locked a file removed meanwhile tries again on the one now at the name, so two scans never
    hold locks on different files for the same port."""

    def __init__(self, port: str, role: str):
        self.port = port
        self.role = role
        self.fd: int | None = None
        self.path: str | None = None

    def acquire(self) -> PortLock:
        if not self.port.startswith("/"):
            return self  # TCP: the endpoint is not ours to lock
        path = lock_path(self.port)
        for _ in range(100):
            fd = self._open(path)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                raise UsageError(
                    f"{self.role} port {self.port} is in use by another scan; stop it, or point the config at "
                    "another port"
                ) from None
            except OSError as exc:
                os.close(fd)
                raise UsageError(f"{self.role} port {self.port}: cannot lock {path}: {exc.strerror or exc}") from None
            try:
                same = os.stat(path, follow_symlinks=False).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                self.fd, self.path = fd, path
                return self
            os.close(fd)  # removed (or replaced) by its last holder after we opened it: again
        raise UsageError(f"{self.role} port {self.port}: the lock file {path} keeps changing; another scan?")

    def _open(self, path: str) -> int:
        try:
            return os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC | os.O_NOFOLLOW, 0o600)
        except OSError as exc:
            if os.path.islink(path):
                raise UsageError(
                    f"{self.role} port {self.port}: the lock file {path} is a symbolic link, not ours; remove it"
                ) from None
            raise UsageError(
                f"{self.role} port {self.port}: cannot open its lock file {path}: {exc.strerror or exc}"
            ) from None

    def release(self) -> None:
        if self.fd is not None and self.path is not None:
            try:
                os.unlink(self.path)  # while still held: a waiting acquirer then retries on a new file
            except OSError:
                pass
            os.close(self.fd)
            self.fd = None

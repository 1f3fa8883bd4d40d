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

from rig.errors import UsageError


def lock_path(port: str) -> str:
    real = os.path.realpath(port)
    return os.path.join(tempfile.gettempdir(), "goniorig-port" + real.replace("/", "_") + ".lock")


class PortLock:
    """The lock on one port; :meth:`acquire` raises UsageError naming a port already in use."""

    def __init__(self, port: str, role: str):
        self.port = port
        self.role = role
        self.fd: int | None = None

    def acquire(self) -> PortLock:
        if not self.port.startswith("/"):
            return self  # TCP: the endpoint is not ours to lock
        try:
            fd = os.open(lock_path(self.port), os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666)
        except OSError:
            return self  # no lock folder: the driver's open still reports its own errors
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise UsageError(
                f"{self.role} port {self.port} is in use by another scan; stop it, or point the config at another port"
            ) from None
        except OSError:
            os.close(fd)
            return self
        self.fd = fd
        return self

    def release(self) -> None:
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None

"""A pseudo-terminal endpoint for serial-device emulators, with a thread that can be stopped cleanly.

The emulator holds the master and keeps the slave open (so master reads do not fail with EIO while
the driver re-opens the port); both ends are raw. A pty ignores baud rate and framing, but the line
speed the driver set is visible through termios, so emulators can refuse bytes sent at the wrong baud.
"""

from __future__ import annotations

import os
import selectors
import termios
import threading
import tty
from collections.abc import Callable

_SPEEDS = {getattr(termios, name): int(name[1:]) for name in dir(termios) if name[:1] == "B" and name[1:].isdigit()}


class PtyServer:
    """Runs ``on_bytes(data)`` in a thread for every chunk the driver writes; ``write`` answers it."""

    def __init__(self, on_bytes: Callable[[bytes], None], name: str = "pty-emulator"):
        self._on_bytes = on_bytes
        self.master, self.slave = os.openpty()
        tty.setraw(self.master)
        tty.setraw(self.slave)
        self.path = os.ttyname(self.slave)
        self._wake_r, self._wake_w = os.pipe()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._stopping = False
        self._closed = False

    def start(self) -> PtyServer:
        self._thread.start()
        return self

    def line_speed(self) -> int | None:
        """The baud rate the driver last set on the port (termios), or None if unknown."""
        try:
            return _SPEEDS.get(termios.tcgetattr(self.slave)[4])
        except termios.error:
            return None

    def write(self, data: bytes) -> None:
        try:
            os.write(self.master, data)
        except OSError:
            pass

    def _run(self) -> None:
        sel = selectors.DefaultSelector()
        sel.register(self.master, selectors.EVENT_READ)
        sel.register(self._wake_r, selectors.EVENT_READ)
        try:
            while not self._stopping:
                for key, _ in sel.select():
                    if key.fd == self._wake_r:
                        return
                    try:
                        data = os.read(self.master, 4096)
                    except OSError:
                        continue
                    if data:
                        self._on_bytes(data)
        finally:
            sel.close()

    def stop(self) -> None:
        """Stop the thread and close every descriptor (idempotent)."""
        if self._closed:
            return
        self._stopping = True
        try:
            os.write(self._wake_w, b"x")
        except OSError:
            pass
        if self._thread.is_alive():
            self._thread.join(timeout=5)
        for fd in (self.master, self.slave, self._wake_r, self._wake_w):
            try:
                os.close(fd)
            except OSError:
                pass
        self._closed = True

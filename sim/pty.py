"""A pseudo-terminal endpoint for serial-device emulators, with a thread that can be stopped cleanly.

The emulator holds only the master; the driver opens the slave path like a serial port. A pty
ignores baud rate and framing, but the line speed the driver set is visible through termios, so
emulators can refuse bytes sent at the wrong baud.

Kernel quirk handled here: after a driver has set 7 data bits or parity on a pty (which Linux
ignores), a later open that asks for them again fails with EINVAL unless the line speed changes in
the same call. So after reading what the driver sent, the emulator notes the line speed of that
session and parks the pty at a marker speed (50 baud, which no device here uses); the driver's next
open then always changes the speed, as it would on a real serial port.
"""

from __future__ import annotations

import os
import select
import termios
import threading
import time
import tty
from collections.abc import Callable

_SPEEDS = {getattr(termios, name): int(name[1:]) for name in dir(termios) if name[:1] == "B" and name[1:].isdigit()}
_IDLE_POLL_MS = 10
_MARKER = termios.B50


class Service:
    """start()/stop() as a context manager, for every emulator (stop must be idempotent)."""

    def start(self):
        raise NotImplementedError

    def stop(self) -> None:
        raise NotImplementedError

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


class PtyServer:
    """Runs ``on_bytes(data)`` in a thread for every chunk the driver writes; ``write`` answers it."""

    def __init__(
        self,
        on_bytes: Callable[[bytes], None],
        name: str = "pty-emulator",
        on_close: Callable[[], None] | None = None,
        clock=None,
    ):
        """``clock``: the world's, to turn :meth:`send`'s rig-second delays into wall time."""
        self._on_bytes = on_bytes
        self.clock = clock
        self._on_close = on_close
        self.master, slave = os.openpty()
        tty.setraw(self.master)
        tty.setraw(slave)
        self.path = os.ttyname(slave)
        os.close(slave)
        self._wake_r, self._wake_w = os.pipe()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._stopping = False
        self._closed = False
        self._session_speed: int | None = None

    def start(self) -> PtyServer:
        self._thread.start()
        return self

    def line_speed(self) -> int | None:
        """The baud rate the driver set on the port for this session (termios), or None if unknown."""
        return self._session_speed

    def _note_speed(self) -> None:
        try:
            attrs = termios.tcgetattr(self.master)
        except termios.error:
            return
        if attrs[4] != _MARKER:
            self._session_speed = _SPEEDS.get(attrs[4])
            attrs[4] = attrs[5] = _MARKER
            try:
                termios.tcsetattr(self.master, termios.TCSANOW, attrs)
            except termios.error:
                pass

    def send(self, data: bytes, delay: float = 0.0) -> None:
        """Write ``data`` after ``delay`` rig seconds (the wall time: delay / the clock's speed-up)."""
        wall = delay / self.clock.speedup if self.clock is not None else delay
        if wall > 2e-5:
            time.sleep(wall)
        self.write(data)

    def write(self, data: bytes) -> None:
        try:
            os.write(self.master, data)
        except OSError:
            pass

    def _run(self) -> None:
        both = select.poll()
        both.register(self.master, select.POLLIN)
        both.register(self._wake_r, select.POLLIN)
        wake_only = select.poll()
        wake_only.register(self._wake_r, select.POLLIN)
        connected = False
        while not self._stopping:
            events = both.poll()
            if any(fd == self._wake_r for fd, _ in events):
                return
            for _fd, ev in events:
                if ev & select.POLLIN:
                    try:
                        data = os.read(self.master, 4096)
                    except OSError:
                        data = b""
                    if data:
                        connected = True
                        self._note_speed()
                        self._on_bytes(data)
                        continue
                if ev & (select.POLLHUP | select.POLLERR):
                    if connected:  # the driver closed the port
                        connected = False
                        self._session_speed = None
                        if self._on_close:
                            self._on_close()
                    if wake_only.poll(_IDLE_POLL_MS):  # nobody has the port open: wait a little
                        return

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
        for fd in (self.master, self._wake_r, self._wake_w):
            try:
                os.close(fd)
            except OSError:
                pass
        self._closed = True

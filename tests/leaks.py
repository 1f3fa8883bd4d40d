"""A fixture that fails a test which leaves threads or file descriptors behind."""

import os
import threading
import time

import pytest


def _fds() -> set[int]:
    return {int(x) for x in os.listdir("/proc/self/fd")}


@pytest.fixture
def no_leaks():
    threads = set(threading.enumerate())
    fds = _fds()
    yield
    deadline = time.monotonic() + 2.0
    while time.monotonic() < deadline:
        extra_threads = [t for t in threading.enumerate() if t not in threads and t.is_alive()]
        extra_fds = _fds() - fds
        if not extra_threads and not extra_fds:
            return
        time.sleep(0.02)
    assert not extra_threads, f"leaked threads: {extra_threads}"
    assert not extra_fds, f"leaked file descriptors: {sorted(extra_fds)}"

"""The port lock files (issue 29): a link planted at a lock file's name is refused, not followed; a
lock file that cannot be opened is an error naming it, not a silent skip; a released lock leaves no
file behind. (Two processes on one port: tests/test_lifecycle.py.)"""

from __future__ import annotations

import os

import pytest

from goniorig.errors import UsageError
from goniorig.portlock import PortLock, lock_path


@pytest.fixture
def port(tmp_path):
    p = tmp_path / "ttyFAKE0"
    p.write_text("")
    yield str(p)
    path = lock_path(str(p))
    if os.path.lexists(path):
        if os.path.isdir(path) and not os.path.islink(path):
            os.rmdir(path)
        else:
            os.unlink(path)


def test_a_released_lock_leaves_no_file_and_a_held_one_is_refused(port):
    a = PortLock(port, "photometer").acquire()
    assert os.path.exists(lock_path(port)) and os.stat(lock_path(port)).st_mode & 0o777 == 0o600
    with pytest.raises(UsageError, match="is in use by another scan"):
        PortLock(port, "photometer").acquire()
    a.release()
    assert not os.path.lexists(lock_path(port))
    b = PortLock(port, "photometer").acquire()  # free again
    b.release()


def test_a_link_planted_at_the_lock_file_is_refused_not_followed(port, tmp_path):
    victim = tmp_path / "victim"
    victim.write_text("precious")
    os.symlink(victim, lock_path(port))
    with pytest.raises(UsageError, match="is a symbolic link, not ours"):
        PortLock(port, "positioner").acquire()
    assert victim.read_text() == "precious" and os.stat(victim).st_mode & 0o777 != 0o600


def test_a_lock_file_that_cannot_be_opened_is_named(port):
    os.mkdir(lock_path(port))
    with pytest.raises(UsageError, match="cannot open its lock file"):
        PortLock(port, "power").acquire()

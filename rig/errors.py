"""Errors a user can cause or meet, each with the exit code the CLI gives it.

Exit codes (also in the README): 0 done, 1 failed (device or data fault), 2 bad usage,
config or input file, 130 interrupted.
"""

from __future__ import annotations

from goniorig.drivers.base import DeviceError


class RigError(Exception):
    """Base of the errors the CLI reports as one line, without a traceback."""

    exit_code = 1


class UsageError(RigError):
    """A bad argument, unit, option or config value (exit 2)."""

    exit_code = 2


class ParameterError(UsageError):
    """A bad argument to a library call, named as the library names it (``model``,
    ``system_step_deg``); the ``rig`` command names it as its option instead (``--model``,
    ``--system-step``: :meth:`named`). ``text`` is what is wrong, as it follows the name."""

    def __init__(self, parameter: str, text: str):
        self.parameter, self.text = parameter, text
        super().__init__(f"{parameter}{text}")

    def named(self, name: str) -> str:
        """The message with the parameter called ``name``."""
        return f"{name}{self.text}"


class ParseError(RigError):
    """A photometric file that cannot be read: says ``FILE:LINE: what is wrong`` (exit 2)."""

    exit_code = 2

    def __init__(self, path: str, line: int | None, message: str):
        self.path = str(path)
        self.line = line
        self.message = message
        where = f"{self.path}:{line}" if line is not None else self.path
        super().__init__(f"{where}: {message}")


class DataError(RigError):
    """Data that is readable but unusable for the asked computation (exit 2)."""

    exit_code = 2


class DamagedChain(RigError):
    """A saved MCMC chain (``rig fit --save``) whose stored bytes, or whose parametrisation, cannot be
    read back (the store's load_chain and the fit's migration raise it)."""


class WriteError(RigError):
    """An output that could not be written: a full disk, a lost permission (exit 1); nothing half
    written is left in its place."""

    exit_code = 1


class Interrupted(Exception):
    """A run stopped on request (first Ctrl-C / SIGTERM after the point, or a second Ctrl-C at once)."""


def _device_error():

    return DeviceError


class ScanFailed(_device_error()):
    """A fault ended the scan (exit 1); the run is marked failed and can be resumed.

    ``run_id`` names the stored run once the executor has marked it.
    """

    run_id: str | None = None

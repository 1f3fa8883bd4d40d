"""What the store raises: a failed write, a run another process holds, a damaged store or chain."""

from __future__ import annotations

from goniorig.errors import DamagedChain, RigError, UsageError

__all__ = ["DamagedChain", "DamagedStore", "RunBusy", "StoreError"]  # DamagedChain: from goniorig.errors


class StoreError(RigError):
    """The store failed to write (disk full, locked, I/O error) after its retries: the run stops (exit 1)."""


class RunBusy(UsageError):
    """Another live process holds the run's lease (exit 2)."""


class DamagedStore(UsageError):
    """A run database that is damaged, foreign or unreadable: ``FILE: what is wrong`` (exit 2)."""

"""Point strategies: how a point, or a group of points, of a plan is measured.

The executor (:mod:`rig.engine`) owns the loop, the commits, interruption, references and the fault
policy; a strategy owns the measurement. Each is registered by name here; the name is stored in the
run's config (``scan.mode``), so ``rig resume`` measures the rest of a run the same way.
"""

from __future__ import annotations

import importlib

from goniorig.strategies.base import Context, Strategy

__all__ = ["Context", "Strategy", "STRATEGIES", "names", "get", "register"]

#: name → "module:Class" (imported when first used)
STRATEGIES: dict[str, str | type] = {
    "step": "goniorig.strategies.step:StepStrategy",
    "fly": "goniorig.strategies.fly:FlyStrategy",
}


def names() -> list[str]:
    return sorted(STRATEGIES)


def register(name: str, cls: str | type) -> None:
    """Add (or replace) a strategy."""
    STRATEGIES[name] = cls


def get(name: str) -> Strategy:
    """A new instance of the strategy ``name`` (ValueError naming the known ones)."""
    try:
        cls = STRATEGIES[name]
    except KeyError:
        raise ValueError(f"unknown scan strategy '{name}'; known: {', '.join(names())}") from None
    if isinstance(cls, str):
        module, _, attr = cls.partition(":")
        cls = getattr(importlib.import_module(module), attr)
    return cls()

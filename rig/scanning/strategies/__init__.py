"""Point strategies: how a point, or a group of points, of a plan is measured.

The executor (:mod:`rig.engine`) owns the loop, the commits, interruption, references and the fault
policy; a strategy owns the measurement. Each is registered by name (:mod:`goniorig.registry`);
the name is stored in the run's config (``scan.mode``), so ``rig resume`` measures the rest of a run the same way.
"""

from __future__ import annotations

from goniorig.registry import STRATEGIES, register_strategy, resolve, strategy_names
from goniorig.scanning.strategies.base import Context, Strategy

__all__ = ["Context", "Strategy", "STRATEGIES", "names", "get", "register"]


def names() -> list[str]:
    return strategy_names()


def register(name: str, cls: str | type) -> None:
    """Add (or replace) a strategy (:func:`goniorig.registry.register_strategy`)."""
    register_strategy(name, cls)


def get(name: str) -> Strategy:
    """A new instance of the strategy ``name`` (ValueError naming the known ones)."""
    try:
        cls = STRATEGIES[name]
    except KeyError:
        raise ValueError(f"unknown scan strategy '{name}'; known: {', '.join(names())}") from None
    instance: Strategy = resolve(cls)()
    return instance

"""Headless Chromium for the tests that look at a page in a real browser (the report, the live view)."""

from __future__ import annotations

import shutil
from pathlib import Path


def chromium() -> str | None:
    """The path of an installed Chromium (or Chrome), or None."""
    for name in ("chromium", "chromium-browser", "google-chrome"):
        if shutil.which(name):
            return shutil.which(name)
    return None


def headless(profile: Path, budget_ms: int, window: str) -> list[str]:
    """The command line of a headless, offline, sandbox-free Chromium with its own profile folder,
    ``budget_ms`` of virtual time for the page's scripts, and a ``window`` of "W,H" pixels."""
    return [
        str(chromium()),
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        f"--user-data-dir={profile}",
        f"--virtual-time-budget={budget_ms}",
        f"--window-size={window}",
    ]

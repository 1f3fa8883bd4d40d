"""What a run tells a person while it goes: the Display interface, and its plain and rich forms."""

from __future__ import annotations

import sys

from goniorig.records import PointRecord


class Display:
    """What the executor tells a person; every method may fail without harming the run."""

    def start(self, total: int, done: int) -> None: ...

    def point(self, rec: PointRecord, done: int, total: int, faults: int) -> None: ...

    def message(self, text: str) -> None: ...

    def gate(self, text: str) -> None:
        """The warm-up gate's state: elapsed time, the last change and the limit."""

    def stop(self) -> None: ...


def fly_text(rec: PointRecord) -> str:
    """On the fly: the ring, the sweep's speed and the blur (the arc its window averaged over)."""
    arc = (rec.extra or {}).get("fly_arc_deg") if "fly" in rec.flags else None
    if not arc or rec.t_end <= rec.t_start:
        return ""
    speed = abs(arc) / (rec.t_end - rec.t_start)
    return f", on the fly: ring γ{rec.target_gamma:g} at {speed:.3g}°/s, blur {abs(arc):.3g}°"


class PlainDisplay(Display):
    """Progress as plain lines on stderr (when it is not a terminal)."""

    def __init__(self, stream=None, every: int = 25):
        self.stream = stream or sys.stderr
        self.every = every

    def start(self, total: int, done: int) -> None:
        print(f"scan: {done}/{total} points done at start", file=self.stream, flush=True)

    def point(self, rec: PointRecord, done: int, total: int, faults: int) -> None:
        if done % self.every == 0 or done == total:
            lux = f"{rec.lux_mean:.4g} lx" if rec.lux_mean is not None else "no reading"
            print(
                f"scan: {done}/{total} points, C{rec.target_c:g} γ{rec.target_gamma:g}: {lux}, faults {faults}"
                f"{fly_text(rec)}",
                file=self.stream,
                flush=True,
            )

    def message(self, text: str) -> None:
        print(f"scan: {text}", file=self.stream, flush=True)

    def gate(self, text: str) -> None:
        print(f"scan: {text}", file=self.stream, flush=True)


class RichDisplay(Display):
    """A rich progress bar: points done of total, ETA, current angles, last lux, faults so far."""

    def __init__(self):
        from rich.console import Console  # deferred: would load rich
        from rich.progress import (  # deferred: would load rich
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeRemainingColumn,
        )

        self.console = Console(stderr=True)
        self.progress = Progress(
            TextColumn("scan"),
            BarColumn(),
            MofNCompleteColumn(),
            TimeRemainingColumn(),
            TextColumn("{task.fields[status]}"),
            console=self.console,
            transient=False,
        )
        self.task = None

    def start(self, total: int, done: int) -> None:
        self.progress.start()
        self.task = self.progress.add_task("scan", total=total, completed=done, status="")

    def point(self, rec: PointRecord, done: int, total: int, faults: int) -> None:
        lux = f"{rec.lux_mean:.4g} lx" if rec.lux_mean is not None else "—"
        self.progress.update(
            self.task,
            completed=done,
            status=f"C{rec.target_c:5.1f}° γ{rec.target_gamma:5.1f}°  {lux}  faults {faults}{fly_text(rec)}",
        )

    def message(self, text: str) -> None:
        self.progress.console.print(text, markup=False, highlight=False)

    def gate(self, text: str) -> None:
        self.progress.update(self.task, status=text)

    def stop(self) -> None:
        self.progress.stop()


def display_for_stderr() -> Display:
    return RichDisplay() if sys.stderr.isatty() else PlainDisplay()

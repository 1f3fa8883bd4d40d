"""The hostile corpus (tests/hostile.py, over 300 inputs): each gets its exit code, no traceback, one
stderr line when it is refused, an answer within a bound, and the run database beside it untouched.

The commands run in this process through the console entry point (``rig.cli.main``, exactly what the
``rig`` script calls), so the corpus costs seconds; a SIGALRM bounds each one, so an input that would
hang (a FIFO, /dev/zero) fails its case instead of the suite."""

from __future__ import annotations

import contextlib
import hashlib
import io
import shutil
import signal
import sys
import time

import pytest
from hostile import corpus

from rig.cli import main

BOUND_S = 20.0


class _Hung(Exception):
    pass


def _alarm(signum, frame):
    raise _Hung


def _run(args) -> tuple[int, str, str, float]:
    out, err = io.StringIO(), io.StringIO()
    old_argv = sys.argv
    sys.argv = ["rig", *args]
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, BOUND_S)
    t = time.monotonic()
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                main()
                code = 0
            except SystemExit as exc:
                code = exc.code if isinstance(exc.code, int) else 1
    except _Hung:
        code = "hung"
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
        sys.argv = old_argv
    return code, out.getvalue(), err.getvalue(), time.monotonic() - t


def _digest(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def cases(sim_run, tmp_path_factory):
    folder = tmp_path_factory.mktemp("hostile")
    db = folder / "runs.sqlite"
    shutil.copy(sim_run[1], db)
    return corpus(folder / "inputs", db, sim_run[2]), db


def test_the_corpus_is_large_and_covers_every_kind(cases):
    all_cases, _ = cases
    assert len(all_cases) >= 300
    commands = {c.args[0] for c in all_cases}
    assert commands >= {"config", "scan", "integrate", "plot", "fit", "export", "report", "show", "resume", "units"}


def test_every_hostile_input_gets_its_exit_code_and_one_line(cases):
    all_cases, db = cases
    before = _digest(db)
    wrong = []
    for case in all_cases:
        code, out, err, took = _run(case.args)
        lines = [line for line in err.splitlines() if line.strip()]
        problems = []
        if code != case.rc:
            problems.append(f"exit {code}, expected {case.rc}")
        if "Traceback" in err:
            problems.append("a traceback")
        if case.rc == 2 and code == 2 and len([x for x in lines if not x.startswith("rig: warning:")]) != 1:
            problems.append(f"{len(lines)} stderr lines")
        if case.rc == 2 and code == 2 and lines and not lines[-1].startswith("rig: "):
            problems.append("no 'rig:' prefix")
        if took > BOUND_S:
            problems.append(f"took {took:.1f} s")
        if problems:
            wrong.append(f"{case.name}: {', '.join(problems)}: {err.strip()[:300]!r}")
    assert _digest(db) == before, "the run database beside the corpus was changed"
    assert not wrong, f"{len(wrong)} of {len(all_cases)} inputs:\n" + "\n".join(wrong)

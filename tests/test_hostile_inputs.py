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

from goniorig.cli import main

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


@pytest.mark.slow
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


def _peak_mb(args, cwd) -> tuple[int, float]:
    """(exit code, peak resident memory in MB) of one `python -m rig ARGS` process, measured by the
    resource module in a wrapper that runs nothing else."""
    import json
    import subprocess

    wrapper = (
        "import json, resource, subprocess, sys\n"
        "rc = subprocess.run([sys.executable, '-m', 'goniorig', *sys.argv[1:]], capture_output=True).returncode\n"
        "print(json.dumps([rc, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024]))\n"
    )
    out = subprocess.run([sys.executable, "-c", wrapper, *args], capture_output=True, text=True, cwd=cwd, timeout=120)
    rc, mb = json.loads(out.stdout)
    return rc, mb


def _ies(nv: int, nh: int) -> str:
    import numpy as np

    v, h = np.linspace(0, 180, nv), np.linspace(0, 360, nh)
    head = "IES:LM-63-2019\n[TEST] big\n[TESTLAB] x\n[ISSUEDATE] 2026-12-17\n[MANUFAC] ACME\nTILT=NONE\n"
    head += f"1 -1 1 {nv} {nh} 1 2 0 0 0\n1 1 10\n"
    angles = " ".join(f"{x:.4f}" for x in v) + "\n" + " ".join(f"{x:.4f}" for x in h) + "\n"
    row = " ".join(f"{x:.1f}" for x in np.maximum(1000 * np.cos(np.radians(v)), 0)) + "\n"
    return head + angles + row * nh


@pytest.mark.slow
def test_the_worst_inputs_stay_under_500_mb(tmp_path, sim_run):
    """Issue 29: a 40 KB dotted key took 1.6 GB, a 16 MiB IES file 1 GB, an export at a 0.01° Type B
    step grew to 23 GB. Each worst input within the stated limits (or refused at them) stays under
    500 MB of peak memory, measured with the resource module."""
    (tmp_path / "dotted.toml").write_text(".".join(["a"] * 20_000) + " = 1\n")
    (tmp_path / "value.toml").write_text('[photometer]\ndriver = "' + "x" * 8_000_000 + '"\n')
    (tmp_path / "fine.ies").write_text(_ies(181, 541))  # 97,921 values: within the 100,000 a file may hold
    (tmp_path / "huge.ies").write_text(_ies(1801, 1801))  # 15.5 MiB (the limit is 16): refused at its counts
    export = ["export", sim_run[2], "--db", str(sim_run[1]), "--format", "ies", "--system", "B", "--system-step"]
    cases = {
        "dotted key": (["config", "check", "dotted.toml"], 2),
        "8 MB value": (["config", "check", "value.toml"], 2),
        "finest file": (["integrate", "fine.ies", "--json"], 0),
        "16 MiB file": (["integrate", "huge.ies"], 2),
        "0.01° Type B": ([*export, "0.01", "--out", "b.ies"], 2),
        "0.5° Type B": ([*export, "0.5", "--out", "b5.ies"], 0),
    }
    assert (tmp_path / "huge.ies").stat().st_size > 15 * 2**20
    for name, (args, want) in cases.items():
        rc, mb = _peak_mb(args, tmp_path)
        assert rc == want, name
        assert mb < 500, (name, mb)

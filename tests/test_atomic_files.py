"""Outputs are written through an unpredictable temporary beside the target (issue 15's symlink
attack): a planted link is never followed, and nothing is left behind when the writing fails."""

import os
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from goniorig.cli import app
from goniorig.files import write_atomic

runner = CliRunner()


def test_planted_links_at_the_old_temporary_names_and_at_the_target_are_not_followed(tmp_path, sim_run_copy):
    db, run_id = sim_run_copy
    victim = tmp_path / "victim"
    victim.write_text("precious")
    for name in ("X.csv.tmp", "X.png.tmp.png", "Y.csv"):  # the names the old writer used, and the target
        os.symlink(victim, tmp_path / name)
    r = runner.invoke(app, ["export", run_id, "--format", "csv", "--out", str(tmp_path / "X.csv"), "--db", str(db)])
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["export", run_id, "--format", "csv", "--out", str(tmp_path / "Y.csv"), "--db", str(db)])
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["plot", run_id, "--kind", "polar", "--out", str(tmp_path / "X.png"), "--db", str(db)])
    assert r.exit_code == 0, r.output
    assert victim.read_text() == "precious"
    assert not (tmp_path / "Y.csv").is_symlink() and (tmp_path / "Y.csv").read_text().startswith("index")
    assert (tmp_path / "X.csv").read_text().startswith("index") and (tmp_path / "X.png").read_bytes()[:4] == b"\x89PNG"
    mask = os.umask(0o022)
    os.umask(mask)
    assert (tmp_path / "X.csv").stat().st_mode & 0o777 == 0o666 & ~mask  # as the umask says (0644 under 022)
    leftovers = [p.name for p in tmp_path.iterdir() if p.name.startswith(".") and p.name.endswith(".tmp")]
    assert leftovers == []


def test_a_failed_write_leaves_neither_a_file_nor_a_temporary(tmp_path):
    def fails(f):
        f.write(b"half")
        raise RuntimeError("disk gone")

    with pytest.raises(RuntimeError, match="disk gone"):
        write_atomic(tmp_path / "out.bin", fails)
    assert list(tmp_path.iterdir()) == []
    write_atomic(tmp_path / "out.bin", np.arange(3, dtype="u1").tobytes())
    assert (tmp_path / "out.bin").read_bytes() == b"\x00\x01\x02" and len(list(tmp_path.iterdir())) == 1


@pytest.mark.wire
def test_a_full_disk_is_one_line_and_leaves_nothing(sim_run_copy, tmp_path):
    """Issue 29: export and plot onto a full disk gave a traceback. The file-size limit stands in for
    a full disk (the write fails with an OS error part-way): one line, exit 1, no file and no hidden
    temporary file left, the store untouched."""
    import resource
    import signal
    import subprocess
    import sys

    db, run_id = sim_run_copy
    before = db.read_bytes()

    def small_disk():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # the write then fails with EFBIG, as ENOSPC would
        resource.setrlimit(resource.RLIMIT_FSIZE, (65536, resource.RLIM_INFINITY))

    out = tmp_path / "out"
    out.mkdir()
    for args in (
        ["export", run_id, "--format", "json", "--out", str(out / "run.json")],
        ["plot", run_id, "--kind", "polar", "--out", str(out / "polar.png")],
    ):
        r = subprocess.run(
            [sys.executable, "-m", "goniorig", *args, "--db", str(db)],
            capture_output=True,
            text=True,
            preexec_fn=small_disk,
            timeout=120,
        )
        assert r.returncode == 1, r.stderr
        assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1
        assert "cannot write" in r.stderr and "nothing was left in its place" in r.stderr
    assert list(out.iterdir()) == []
    assert db.read_bytes() == before


def test_a_crafted_run_id_cannot_put_a_file_outside_the_folder(sim_run_copy, tmp_path):
    """Issue 29: the report of a run id holding '/' (a crafted database) was a traceback, and its
    name could reach outside the folder. Output names take the id made safe (rig.files.file_stem)."""
    import sqlite3

    from goniorig import api
    from goniorig.files import file_stem

    db, run_id = sim_run_copy
    crafted = "../../evil/" + run_id
    con = sqlite3.connect(db)
    with con:
        for table in ("runs", "points", "samples", "events", "fits", "stability"):
            con.execute(f"UPDATE {table} SET run_id=? WHERE run_id=?", (crafted, run_id))
    con.close()
    out = tmp_path / "a" / "b"
    path = api.open_run(crafted, db).report(out, max_steps=400)
    assert path.parent == out and path.name == f"report-{file_stem(crafted)}.html"
    assert "/" not in file_stem(crafted) and not file_stem(crafted).startswith(".")
    assert not (tmp_path / "evil").exists()


def test_temporary_files_a_killed_writer_left_are_removed(tmp_path):
    """Issue 29: killed writers left hidden .tmp files behind. A later write to the same name removes
    those whose process is gone, and leaves a live writer's alone."""
    import subprocess
    import sys

    from goniorig.files import write_atomic

    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    gone = int(dead.stdout)
    target = tmp_path / "x.csv"
    orphan = tmp_path / f".x.csv.{gone}.abc123.tmp"
    live = tmp_path / f".x.csv.{os.getpid()}.def456.tmp"  # this process: a write in progress
    other = tmp_path / f".y.csv.{gone}.ghi789.tmp"  # another file's
    for p in (orphan, live, other):
        p.write_text("partial")
    write_atomic(target, b"index\n")
    assert target.read_bytes() == b"index\n"
    assert not orphan.exists() and live.exists() and other.exists()


def test_only_the_shared_memory_folder_under_dev_may_be_written(tmp_path):
    """/proc, /sys and /dev hold the kernel's files and devices, refused as destinations before any
    work; /dev/shm is the one folder there of ordinary files (a tmpfs), and is allowed."""
    from goniorig.errors import UsageError
    from goniorig.files import check_destination

    for refused in ("/dev/x.ies", "/dev/shmx/a.ies", "/proc/self/x.csv", "/sys/x.png"):
        with pytest.raises(UsageError, match="a system folder"):
            check_destination(refused)
    if os.access("/dev/shm", os.W_OK):
        assert check_destination("/dev/shm/goniorig-test-x.ies") == Path("/dev/shm/goniorig-test-x.ies")
        assert check_destination("/dev/shm/goniorig-test-folder", folder=True).name == "goniorig-test-folder"
    assert check_destination(tmp_path / "x.ies") == tmp_path / "x.ies"

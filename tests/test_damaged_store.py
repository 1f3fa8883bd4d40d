"""Every damaged run database (tests/damaged_stores.py, 49 kinds) gets one line, ``rig: FILE: what is
wrong``, exit 2, from a real process — and is left exactly as it was, by reading and writing commands
alike (a scan never appends a run to a file that fails its checks).

``rig show`` runs as a real process for every damage (the interpreter's own exit code and stderr:
no traceback at exit, nothing printed past the line); ``integrate``, ``resume`` and ``scan`` run the
same command functions in this process (typer's CliRunner), with the same checks, because a real
interpreter for each of them cost 49 × 1.3 s of the suite and shows nothing ``show`` does not."""

from __future__ import annotations

import hashlib
import shutil
import stat

import pytest
from damaged_stores import DAMAGES, INITIALISABLE, RUN_LEVEL
from procs import one_line, run
from typer.testing import CliRunner

from goniorig.cli import app

NAMES: dict = {}


pytestmark = pytest.mark.wire


def damaged_name(db) -> str:
    return NAMES[db]


def _fingerprint(folder):
    """Every file beside the database, with its bytes' hash (a directory or FIFO by its kind)."""
    out = {}
    for p in sorted(folder.iterdir()):
        mode = p.lstat().st_mode
        if stat.S_ISREG(mode):
            out[p.name] = hashlib.sha256(p.read_bytes()).hexdigest()
        else:
            out[p.name] = stat.S_IFMT(mode)
    return out


@pytest.fixture
def damaged(sim_run, tmp_path, request):
    folder = tmp_path / "store"
    folder.mkdir()
    db = folder / "runs.sqlite"
    shutil.copy(sim_run[1], db)
    DAMAGES[request.param](db, sim_run[2])
    NAMES[db] = request.param
    yield db, sim_run[2]
    folder.chmod(0o755)
    if db.exists() and not db.is_symlink() and db.is_file():
        db.chmod(0o644)


@pytest.mark.parametrize("damaged", sorted(DAMAGES), indirect=True)
def test_a_damaged_store_gets_one_line_and_is_not_touched(damaged, tmp_path):
    db, run_id = damaged
    before = _fingerprint(db.parent)
    r = run("show", run_id, "--db", db, timeout=60)  # a real process
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert one_line(r.stderr).startswith(f"rig: {db}"), r.stderr
    cli = CliRunner()
    r = cli.invoke(app, ["integrate", run_id, "--db", str(db)])
    assert r.exit_code == 2, (r.exit_code, r.output)
    assert one_line(r.stderr).startswith(f"rig: {db}"), r.stderr
    r = cli.invoke(app, ["resume", run_id, "--db", str(db)])  # a complete run may say so first
    assert r.exit_code == 2 and one_line(r.stderr), r.output
    assert _fingerprint(db.parent) == before
    if damaged_name(db) not in RUN_LEVEL | INITIALISABLE:  # a file that fails its checks never gets a new run
        scan = cli.invoke(app, ["scan", "--sim", "--grid", "90x45", "--db", str(db)])
        assert scan.exit_code == 2 and one_line(scan.stderr).startswith(f"rig: {db}"), scan.output
        assert _fingerprint(db.parent) == before


def test_the_corpus_is_big_enough():
    assert len(DAMAGES) >= 30


@pytest.mark.parametrize("damaged", sorted(DAMAGES), indirect=True)
def test_the_listing_of_a_damaged_store_is_a_list_or_one_line_and_touches_nothing(damaged):
    """`rig runs` checks only the pages it reads (the runs and meta tables; issue 29: a full check
    of a 700 MB store took 2.3 s). Whatever the damage, it lists or refuses in one line, and
    leaves the file as it was."""
    from goniorig import api
    from goniorig.errors import RigError

    db, _ = damaged
    before = _fingerprint(db.parent)
    try:
        rows = api.runs(db)
    except RigError as exc:
        assert "\n" not in str(exc) and str(exc).startswith(str(db)), str(exc)
    else:
        assert isinstance(rows, list)
    assert _fingerprint(db.parent) == before

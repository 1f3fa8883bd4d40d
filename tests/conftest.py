import os
import shutil
import sys
import tempfile
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

# The suite starts hundreds of Python processes (xdist's workers, the wire lane's `rig` processes).
# Where the environment says not to write bytecode (PYTHONDONTWRITEBYTECODE, set in some containers),
# every one of them compiled the package again, and pytest rewrote every test module's asserts again
# in each worker (about 3.5 s a worker and 70 ms a `rig` process on this machine). The suite keeps
# bytecode caches (in the gitignored __pycache__ folders) for itself and the processes it starts;
# what they run is the same.
os.environ.pop("PYTHONDONTWRITEBYTECODE", None)
sys.dont_write_bytecode = False


def _files_in_memory(folder: Path = Path("/dev/shm"), room: int = 1 << 30) -> None:
    """The suite's files (pytest's tmp_path, tempfile's, those of the processes it starts) on a tmpfs
    where one with room is writable and TMPDIR is not set: the store commits each point with an
    fsync (synchronous=FULL), which costs nothing there (on this machine the fast lane took 98.9 s
    on tmpfs and 104.5 s on disk, one run each: within the machine's noise). What the tests run
    and check is the same; elsewhere they use the disk.
    A test's files are kept only when it fails (``tmp_path_retention_policy``), so that the tmpfs's
    memory is given back."""
    if "TMPDIR" in os.environ or not folder.is_dir() or not os.access(folder, os.W_OK | os.X_OK):
        return
    if shutil.disk_usage(folder).free < room:
        return
    os.environ["TMPDIR"] = str(folder)
    tempfile.tempdir = None  # tempfile reads TMPDIR again


_files_in_memory()

from leaks import no_leaks  # noqa: E402,F401  (fixture)


@pytest.hookimpl(optionalhook=True)  # xdist's hook: without xdist (-p no:xdist) it is not called
def pytest_xdist_auto_num_workers(config) -> int:
    """How many workers ``-n auto`` starts: one a core for the fast lane (``-m "not wire …"``: its
    tests compute), one more than the cores where the wire lane runs, whose tests wait on the
    processes they start, on sleeps and on timeouts, and leave a core idle meanwhile (the whole
    suite on this 2-core machine, idle: 6:02 on two workers, 5:28 on three, 5:46 on four; the fast
    lane 101 s on two, 103 s on three)."""
    cores = os.cpu_count() or 2
    wire_excluded = "not wire" in (config.getoption("markexpr", "") or "")
    return cores if wire_excluded else cores + 1


@pytest.fixture(scope="session")
def sim_run(tmp_path_factory):
    """One simulated run shared by the output, fit and API tests: (dir, db, run_id, flux_lm).

    A 1000 lm cos⁶ spot on a 15° × 5° grid, with the power meter, made through ``rig scan --sim``.
    Tests that change the store work on a copy (:func:`sim_run_copy`).
    """
    import json

    from typer.testing import CliRunner

    from goniorig.cli import app

    tmp = tmp_path_factory.mktemp("sim-run")
    cfg = tmp / "rig.toml"
    cfg.write_text(
        '[scan]\ngrid = "15x5"\nreference_every = 50\n[sim]\nspeedup = 200\nwarmup_flux_rel = 0.0\n'
        'luminaire = "spot:flux=1000,s=6"\n[power]\nevery_points = 20\n'
        '[luminaire]\nmanufacturer = "ACME Lighting"\ncatalogue_number = "DL-100"\nluminous_diameter_m = 0.08\n'
    )
    db = tmp / "runs.sqlite"
    r = CliRunner().invoke(app, ["scan", "--sim", "--config", str(cfg), "--db", str(db), "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    return tmp, db, out["run_id"], out["flux_lm"]


@pytest.fixture
def sim_run_copy(sim_run, tmp_path):
    """The shared run in a database of this test's own: (db, run_id)."""
    import shutil

    db = tmp_path / "runs.sqlite"
    shutil.copy(sim_run[1], db)
    return db, sim_run[2]

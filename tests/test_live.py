"""The live view (issue 27): a page on 127.0.0.1 that fills in as a scan's points arrive, read from
the store, so it follows a scan of another process too. Its state is checked against the store;
the page in headless Chromium has no error and draws more points after more have arrived."""

from __future__ import annotations

import json
import re
import shutil
import sqlite3
import subprocess
import urllib.request

import numpy as np
import pytest
from browser import chromium, headless
from typer.testing import CliRunner

from goniorig.analysis.reduction import intensities
from goniorig.cli import app
from goniorig.outputs.live import LiveServer, state
from goniorig.scanning.plan import MEASURE
from goniorig.store import Store

runner = CliRunner()


def _keep_first(db, run_id: str, n: int) -> None:
    """Cut a stored run back to its first ``n`` points, as if the scan were still running."""
    with sqlite3.connect(db) as c:
        c.execute("DELETE FROM samples WHERE run_id=? AND idx>=?", (run_id, n))
        c.execute("DELETE FROM points WHERE run_id=? AND idx>=?", (run_id, n))
        c.execute("UPDATE runs SET status='running' WHERE run_id=?", (run_id,))


def test_the_state_is_the_stores(sim_run_copy):
    db, run_id = sim_run_copy
    s = state(db, run_id[:-2])
    with Store(db) as st:
        run, points = st.run(run_id), st.points(run_id)
    _, i_cd, _, good, _, _, _ = intensities(run, points, deblurred=False)
    measured = [p for p in good if p.kind == MEASURE]
    assert s["run_id"] == run_id and s["status"] == "complete"
    assert s["points_done"] == s["points_planned"] == len(measured) == len(s["points"])
    assert s["max_cd"] == pytest.approx(float(np.max(i_cd)))
    assert s["gate"] is None or s["gate"]["verdict"] in ("stable", "waiting", "timeout")
    assert s["eta_rig_s"] is None  # nothing left to measure


def test_a_running_scan_shows_its_progress_and_time_left(sim_run_copy):
    db, run_id = sim_run_copy
    _keep_first(db, run_id, 120)
    s = state(db, "latest")
    assert s["status"] in ("running", "stale") and 0 < s["points_done"] < s["points_planned"]
    assert s["eta_rig_s"] > 0


@pytest.mark.wire  # a server on 127.0.0.1
def test_the_server_serves_the_page_and_the_state_and_leaves_nothing_running(sim_run_copy, no_leaks):
    db, run_id = sim_run_copy
    with LiveServer(db, run_id) as server:
        assert server.url.startswith("http://127.0.0.1:")
        page = urllib.request.urlopen(server.url, timeout=10).read().decode()
        assert '<canvas id="polar"' in page and "state.json" in page
        got = json.loads(urllib.request.urlopen(server.url + "state.json", timeout=10).read())
        assert got["run_id"] == run_id and got["points_done"] > 400
    missing = LiveServer(db, "zz-none")
    with missing:
        got = json.loads(urllib.request.urlopen(missing.url + "state.json", timeout=10).read())
    assert "no run 'zz-none'" in got["error"]
    with pytest.raises(Exception, match="this machine only"):
        LiveServer(db, run_id, host="0.0.0.0")


@pytest.mark.wire  # 127.0.0.1 and a Chromium process
@pytest.mark.skipif(
    chromium() is None,
    reason="headless Chromium is not installed here (.ci/run installs Debian's chromium with apt-get when it can)",
)
def test_the_page_in_headless_chromium_draws_the_points_as_they_arrive(sim_run, tmp_path):
    _, full, run_id, _ = sim_run
    db = tmp_path / "live.sqlite"
    shutil.copy(full, db)
    _keep_first(db, run_id, 150)
    base = headless(tmp_path / "profile", 4000, "1000,800")

    def look(url: str, shot) -> tuple[int, int]:
        dom = subprocess.run([*base, "--dump-dom", url], capture_output=True, text=True, timeout=120).stdout
        m = re.search(r'<body data-drawn="(\d+)" data-errors="(\d+)"', dom)
        assert m, dom[:400]
        subprocess.run([*base, f"--screenshot={shot}", url], capture_output=True, timeout=120)
        return int(m.group(1)), int(m.group(2))

    with LiveServer(db, "latest") as server:
        early, errors_early = look(server.url, tmp_path / "a.png")
        shutil.copy(full, db)  # the scan went on: every point stored
        late, errors_late = look(server.url, tmp_path / "b.png")
    assert errors_early == errors_late == 0
    assert 0 < early < late
    import matplotlib.image as mpimg

    a, b = mpimg.imread(tmp_path / "a.png"), mpimg.imread(tmp_path / "b.png")
    assert a.shape == b.shape == (800, 1000, a.shape[2])
    assert float(np.mean(np.abs(a[..., :3] - b[..., :3]))) > 1e-3  # the drawing changed between the two


@pytest.mark.wire  # a server on 127.0.0.1
def test_rig_live_refuses_a_bad_port(sim_run_copy):
    db, _ = sim_run_copy
    with LiveServer(db) as taken:
        port = int(taken.url.rsplit(":", 1)[1].strip("/"))
        r = runner.invoke(app, ["live", "latest", "--port", str(port), "--db", str(db)])
    assert r.exit_code == 2 and f"--port {port}: cannot serve the live view there" in r.stderr

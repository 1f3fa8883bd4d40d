"""Run ids a lab can type (issue 27): shown whole in ``rig runs`` (also piped, at 80 columns), a
unique prefix or ``latest`` accepted wherever a run id is, and a resume hint that pastes as it is."""

from __future__ import annotations

import json
import shlex
import shutil
import subprocess
import sys
import time

import pytest
from typer.testing import CliRunner

from goniorig import api
from goniorig.cli import app
from goniorig.store import Store

runner = CliRunner()


@pytest.fixture
def three_runs(sim_run_copy):
    """The shared complete run and two more created after it (their ids share a prefix up to the
    second they were made in): (db, [ids in order of creation])."""
    db, first = sim_run_copy
    with Store(db) as st:
        run = st.run(first)
        made = [
            st.create_run(run.config, run.config_hash, run.config_source, run.plan, "spot", "", "test")
            for _ in range(2)
        ]
        for run_id in made:
            st.set_status(run_id, "interrupted")
            st.release(run_id)
    return db, [first, *made]


def _common_prefix(a: str, b: str) -> str:
    n = 0
    while n < min(len(a), len(b)) and a[n] == b[n]:
        n += 1
    return a[:n]


def test_an_id_a_unique_prefix_and_latest_name_one_run(three_runs):
    db, ids = three_runs
    with Store(db) as st:
        assert st.resolve(ids[0]) == ids[0]
        assert st.resolve("latest") == ids[2]
        for run_id in ids:
            others = [o for o in ids if o != run_id]
            shared = max(len(_common_prefix(run_id, o)) for o in others)
            assert st.resolve(run_id[: shared + 1]) == run_id


def test_an_ambiguous_or_unknown_prefix_is_refused_naming_the_candidates(three_runs):
    db, ids = three_runs
    shared = _common_prefix(ids[1], ids[2])
    r = runner.invoke(app, ["show", shared, "--db", str(db)])
    assert r.exit_code == 2
    line = r.stderr.strip()
    assert "\n" not in line and ids[1] in line and ids[2] in line and "give more of it" in line
    r = runner.invoke(app, ["show", "zz-not-a-run", "--db", str(db)])
    assert r.exit_code == 2 and "no run 'zz-not-a-run'" in r.stderr


@pytest.mark.parametrize(
    "command",
    [
        ["show", "--json"],
        ["integrate", "--json"],
        ["export", "--format", "csv", "--out", "{tmp}/out.csv"],
        ["plot", "--kind", "polar", "--out", "{tmp}/polar.png"],
        ["fit", "--model", "spot", "--max-steps", "200", "--json"],
    ],
    ids=["show", "integrate", "export", "plot", "fit"],
)
def test_every_command_that_takes_a_run_takes_a_prefix_and_latest(sim_run_copy, tmp_path, command):
    db, run_id = sim_run_copy
    args = [a.replace("{tmp}", str(tmp_path)) for a in command]
    for ref in (run_id[:-1], "latest"):
        r = runner.invoke(app, [args[0], ref, *args[1:], "--db", str(db)])
        assert r.exit_code == 0, (ref, r.output)
        if "--json" in args:
            out = json.loads(r.stdout)
            assert out.get("run_id", out.get("source")) in (run_id, f"run {run_id}")


def test_resume_takes_latest(three_runs):
    # the latest run is an interrupted one made without points: resume resolves it (and then refuses
    # nothing about the reference; whatever it says names the resolved id)
    db, ids = three_runs
    r = runner.invoke(app, ["resume", "latest", "--db", str(db), "--json"])
    assert "latest" not in r.stderr
    assert ids[2] in r.output or ids[2] in r.stderr, r.output


def test_runs_piped_at_80_columns_shows_every_id_whole(three_runs, monkeypatch):
    monkeypatch.setenv("COLUMNS", "80")
    db, ids = three_runs
    r = runner.invoke(app, ["runs", "--db", str(db)])  # CliRunner's stdout is not a terminal
    assert r.exit_code == 0
    lines = r.stdout.splitlines()
    assert lines[0].split() == ["run", "status", "points", "created", "luminaire"]
    assert [ln.split()[0] for ln in lines[1:]] == ids
    assert "…" not in r.stdout and "│" not in r.stdout


def test_runs_on_a_narrow_terminal_keeps_the_id_column_whole(three_runs):
    from rich.console import Console

    from goniorig import present

    db, ids = three_runs
    console = Console(width=60, record=True, force_terminal=True)
    console.print(present.runs(api.runs(db)))
    text = console.export_text()
    for run_id in ids:
        assert run_id in text


def test_the_resume_hint_names_the_database_unless_it_is_the_default(tmp_path, monkeypatch):
    monkeypatch.delenv("RIG_DB", raising=False)
    monkeypatch.chdir(tmp_path)
    assert api.resume_command("r1", "rig-runs.sqlite") == "rig resume r1"
    other = tmp_path / "my runs" / "lab.sqlite"
    cmd = api.resume_command("r1", other)
    assert shlex.split(cmd) == ["rig", "resume", "r1", "--db", str(other)]
    monkeypatch.setenv("RIG_DB", str(tmp_path / "rig-runs.sqlite"))
    assert "--db" in api.resume_command("r1", "rig-runs.sqlite")


def test_an_interrupted_runs_result_carries_the_pastable_command(three_runs):
    from goniorig import present

    db, ids = three_runs
    row = api.open_run(ids[2], db).result()
    assert row["resume_command"] == f"rig resume {ids[2]} --db {db.resolve()}"
    assert present.result(row)[-1] == f"resume with: {row['resume_command']}"


@pytest.mark.wire
def test_in_tmux_at_80_columns_ids_are_whole_and_a_prefix_and_latest_work(three_runs, tmp_path):
    """A real terminal 80 columns wide (a detached tmux session, its pane captured as text, lines
    not re-joined): ``rig runs`` shows every id whole on one line of its table, and ``rig show`` of
    a unique prefix and of ``latest`` names the run each resolved to."""
    tmux = shutil.which("tmux")
    if tmux is None:
        pytest.skip("tmux is not installed")
    db, ids = three_runs
    rig, q = f"{shlex.quote(sys.executable)} -m goniorig", shlex.quote(str(db))
    script = tmp_path / "session.sh"
    script.write_text(
        f"echo __runs__; {rig} runs --db {q}\n"
        f"echo __prefix__; {rig} show {ids[0][:-2]} --db {q} | head -3\n"
        f"echo __latest__; {rig} show latest --db {q} | head -3\n"
        "echo __done__; sleep 60\n"
    )
    base = [tmux, "-S", str(tmp_path / "t.sock"), "-f", "/dev/null"]
    subprocess.run([*base, "new-session", "-d", "-x", "80", "-y", "60", f"bash {script}"], check=True)
    try:
        deadline, text = time.monotonic() + 120, ""
        while "__done__" not in text and time.monotonic() < deadline:
            time.sleep(0.3)
            text = subprocess.run([*base, "capture-pane", "-p", "-S", "-"], capture_output=True, text=True).stdout
        width = subprocess.run([*base, "display", "-p", "#{pane_width}"], capture_output=True, text=True).stdout
    finally:
        subprocess.run([*base, "kill-server"], capture_output=True)
    assert "__done__" in text, text
    assert width.strip() == "80"
    runs = text.split("__runs__")[1].split("__prefix__")[0]
    prefix = text.split("__prefix__")[1].split("__latest__")[0]
    latest = text.split("__latest__")[1].split("__done__")[0]
    assert all(any(run_id in ln for ln in runs.splitlines()) for run_id in ids), runs
    assert "…" not in runs and max(len(ln) for ln in runs.splitlines()) <= 80
    assert ids[0] in prefix and ids[2] in latest, (prefix, latest)

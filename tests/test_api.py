"""The Python API: the README's example runs, and the API gives what the CLI prints (one source)."""

import json
import subprocess
import sys
from importlib import resources
from pathlib import Path

import pytest
from typer.testing import CliRunner

import goniorig
from goniorig.cli import app
from goniorig.errors import UsageError

ROOT = Path(__file__).resolve().parent.parent
runner = CliRunner()


@pytest.mark.slow
def test_the_from_python_example_gives_a_flux_a_fit_and_a_plot(tmp_path, no_leaks):
    r = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "from_python.py"), str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout.strip().splitlines()[-1])
    truth = out["truth_lm"]
    assert abs(out["flux_lm"] - truth) <= 3 * out["flux_u_lm"], out
    assert out["fit_model"].split("+")[0] == "spot"
    phi = out["fit_flux"]
    m = phi["median"]  # the 95 % interval, widened to about 3σ as in test_truth: one run decides here
    assert m - 1.5 * (m - phi["lo95"]) <= truth <= m + 1.5 * (phi["hi95"] - m), out
    png = Path(out["plot"]).read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000


def test_the_api_gives_what_the_cli_prints(sim_run):
    _, db, run_id, _ = sim_run
    run = goniorig.open_run(run_id, db)
    show = json.loads(runner.invoke(app, ["show", run_id, "--db", str(db), "--json"]).stdout)
    assert json.loads(json.dumps(run.info().as_dict())) == show
    integrate = json.loads(runner.invoke(app, ["integrate", run_id, "--db", str(db), "--json"]).stdout)
    assert run.summary()["flux_lm"] == integrate["flux_lm"] == run.flux().flux_lm
    res = run.result()
    assert {"run_id", "status", "flux_lm", "flux_u_lm", "warnings", "sim_truth_flux_lm", "rig_time_s"} <= set(res)
    assert abs(res["flux_lm"] - res["sim_truth_flux_lm"]) <= 3 * res["flux_u_lm"]
    dist = run.distribution()
    assert dist.input_watts == pytest.approx(run.flux().power_w)
    assert [r["run_id"] for r in goniorig.runs(db)] == [run_id]


def test_results_are_typed_objects_that_read_as_their_json(sim_run, tmp_path):
    """Issue 27: the API's results are frozen dataclasses with typed fields (goniorig.results), and
    each also reads as the ``--json`` object it is printed as, so key access keeps working."""
    import dataclasses

    from goniorig.results import Conversion, DryRun, Export, RunInfo, RunResult, RunStatus

    _, db, run_id, _ = sim_run
    run = goniorig.open_run(run_id, db)
    res = run.result()
    assert isinstance(res, RunResult) and res.flux_lm == res["flux_lm"] == run.flux().flux_lm
    assert res.run_id == run_id and res.status == "complete" and res.resume_command is None
    assert "resume_command" not in res and dict(res) == res.as_dict()  # absent where it does not apply
    cli = json.loads(runner.invoke(app, ["show", run_id, "--db", str(db), "--json"]).stdout)
    info = run.info()
    assert isinstance(info, RunInfo) and info.event_counts == cli["event_counts"] and info.points_done > 0
    with pytest.raises(dataclasses.FrozenInstanceError):
        info.status = "complete"  # type: ignore[misc]
    (listed,) = goniorig.runs(db)
    assert isinstance(listed, RunStatus) and listed.run_id == run_id and listed.points_done == info.points_done
    dry = goniorig.dry_run(goniorig.scan_config(grid="30x10")[0])
    assert isinstance(dry, DryRun) and dry.points == dry["points"] > 0 and dry.warmup_min_s == 1800.0
    conv = goniorig.convert(ROOT / "examples" / "downlight.ies", "ldt", tmp_path / "d.ldt")
    assert isinstance(conv, Conversion) and conv.flux_lm == pytest.approx(conv.source_flux_lm, rel=1e-3)
    exp = run.export("ies", tmp_path / "r.ies")
    assert isinstance(exp, Export) and exp.file == str(tmp_path / "r.ies") and "symmetry" not in exp
    assert exp.resampled is False  # the session run was measured on the export's 15 × 5 grid


def test_ci_runs_mypy_strict_over_the_api():
    """``.ci/typecheck`` (mypy --strict over goniorig.api, its result types, the package's lazy
    names and examples/from_python.py, then mypy over the drivers and the scan layer) is a step of
    ``.ci/run``, after the README's test command: it ran here too until session 16, where it cost
    19 s of the suite to repeat what CI's own step judges."""
    run = (ROOT / ".ci" / "run").read_text()
    assert "bash .ci/typecheck" in run.split('bash -c "$test_cmd"', 1)[1]
    script = (ROOT / ".ci" / "typecheck").read_text()
    assert "--strict" in script and "goniorig/api.py goniorig/results.py from_python.py" in script


def test_a_file_through_the_api(tmp_path):
    f = goniorig.read_file(ROOT / "examples" / "downlight.ies")
    cli = json.loads(runner.invoke(app, ["integrate", str(ROOT / "examples" / "downlight.ies"), "--json"]).stdout)
    assert f.summary()["flux_lm"] == pytest.approx(cli["flux_lm"]) and cli["flux_lm"] == pytest.approx(1200, rel=0.01)
    out = f.plot("cartesian", tmp_path / "c.svg")
    assert out.read_text().lstrip().startswith("<?xml")
    with pytest.raises(UsageError, match="^save keeps a chain with a run"):
        f.fit(save=True)
    with pytest.raises(UsageError, match="^kind must be one of"):
        f.plot("pie", tmp_path / "p.png")


def test_errors_name_the_thing(tmp_path, sim_run):
    with pytest.raises(UsageError, match="none.sqlite: no such run database"):
        goniorig.open_run("r-none", tmp_path / "none.sqlite")
    with pytest.raises(UsageError, match="no run 'r-none' in"):
        goniorig.open_run("r-none", sim_run[1])
    with pytest.raises(UsageError, match="^model must be spot, lambert, iso or auto"):
        goniorig.read_file(ROOT / "examples" / "downlight.ies").fit("cone")


def test_the_library_names_its_parameters_and_the_command_its_options(tmp_path):
    """Issue 26: an error of the library names the parameter as the library calls it; the same
    error at the ``rig`` command names the option that gives it."""
    from goniorig.errors import ParameterError

    src = ROOT / "examples" / "downlight.ies"
    cases = [
        (lambda: goniorig.read_file(src).fit("cone"), "model", ["fit", str(src), "--model", "cone"], "--model"),
        (
            lambda: goniorig.convert(src, "ldt", tmp_path / "x.ldt", system="B"),
            "system",
            ["convert", str(src), "--to", "ldt", "--system", "B", "--out", str(tmp_path / "x.ldt")],
            "--system",
        ),
        (
            lambda: goniorig.convert(src, "ies", tmp_path / "x.ies", system="B", system_step_deg=7.0),
            "system_step_deg",
            ["convert", str(src), "--system", "B", "--system-step", "7", "--out", str(tmp_path / "x.ies")],
            "--system-step",
        ),
    ]
    for call, parameter, argv, option in cases:
        with pytest.raises(ParameterError) as exc:
            call()
        assert exc.value.parameter == parameter and str(exc.value).startswith(parameter)
        assert "--" not in str(exc.value)
        r = runner.invoke(app, argv)
        assert r.exit_code == 2 and r.stderr.startswith(f"rig: {option}"), r.stderr
        assert r.stderr.strip() == f"rig: {exc.value.named(option)}"


def test_the_package_exports_the_api_lazily_and_is_typed():
    assert all(callable(getattr(goniorig, name)) for name in goniorig.__all__)
    with pytest.raises(AttributeError):
        goniorig.no_such_name  # noqa: B018
    code = "import sys, goniorig; print('numpy' in sys.modules, 'goniorig.api' in sys.modules)"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.stdout.split() == ["False", "False"]  # `import goniorig` stays light
    for pkg in ("goniorig", "goniorig.drivers", "goniorig.sim"):
        assert resources.files(pkg).joinpath("py.typed").is_file()


def test_a_large_file_is_thinned_for_the_fit_by_its_stated_rule():
    """A 1° × 0.5° asymmetric grid (360 × 181 = 65,160 directions) is thinned to at most 4,000 by
    every k-th C plane and m-th γ (ends kept); the fit data say how, and keep the pole and the edge."""
    from analytic import spot

    from goniorig.analysis.fit import MAX_FIT_POINTS, FitData
    from goniorig.photometry.distribution import Symmetry

    dist = spot(8.0, Symmetry.NONE, step=0.5)
    data = FitData.from_distribution(dist, "big.ies")
    note = data.subsampled
    assert note is not None and note["from_points"] > MAX_FIT_POINTS >= note["to_points"]
    assert data.lux.size <= MAX_FIT_POINTS
    assert data.gamma_deg.min() == 0.0 and data.gamma_deg.max() == dist.gamma_deg[-1]
    small = FitData.from_distribution(spot(8.0, Symmetry.AXIAL, step=5.0), "small.ies")
    assert small.subsampled is None


def test_fit_progress_reports_steps_tau_and_eta(tmp_path):
    from analytic import spot

    from goniorig.outputs.formats import WRITERS

    p = tmp_path / "spot.ies"
    p.write_text(WRITERS["ies"].text(spot(8.0), False))
    seen = []
    goniorig.read_file(p).fit("spot", max_steps=600, progress=lambda *a: seen.append(a))
    assert seen and all(name == "spot" for name, *_ in seen)
    steps = [s for _, s, *_ in seen]
    assert steps == sorted(steps) and steps[-1] <= 600
    assert all(eta >= 0 for *_, eta in seen) and all(m == 600 for _, _, m, _, _ in seen)

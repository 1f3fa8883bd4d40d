"""Config a lab can trust before it scans (issue 27): one ``[bus]`` for the servos' shared port,
``rig config check`` judging the near field against ``[luminaire]``, ``rig doctor`` asking every
configured device whether it answers, and a port that cannot be opened named with its device and key."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from goniorig.cli import app
from goniorig.config import from_dict, load

runner = CliRunner()


def test_doctor_asks_every_device_of_the_simulated_rig(tmp_path, no_leaks):
    cfg = tmp_path / "rig.toml"
    cfg.write_text('[power]\ndriver = "sdm120"\n[relay]\n')
    r = runner.invoke(app, ["doctor", "--sim", "--config", str(cfg), "--json"])
    assert r.exit_code == 0, r.output
    rows = {row["role"]: row for row in json.loads(r.stdout)}
    assert set(rows) == {"positioner", "photometer", "power", "relay"} and all(x["ok"] for x in rows.values())
    assert rows["positioner"]["answer"]["c_deg"] == pytest.approx(0.0, abs=0.1)
    assert rows["photometer"]["answer"]["lux"] > 0  # the simulated spot, on the axis at home
    assert rows["power"]["answer"]["voltage_v"] == pytest.approx(230.0, rel=0.02)
    assert rows["relay"]["answer"]["light_on"] is True  # asked, not switched
    text = runner.invoke(app, ["doctor", "--sim", "--config", str(cfg)]).stdout.splitlines()
    assert [line.split()[:2] for line in text] == [["ok", r] for r in ("positioner", "photometer", "power", "relay")]


def test_doctor_names_what_does_not_answer_and_its_key(tmp_path):
    cfg = tmp_path / "rig.toml"
    cfg.write_text(f'[bus]\nport = "{tmp_path}/no-bus"\n[photometer]\nport = "{tmp_path}/no-meter"\n')
    r = runner.invoke(app, ["doctor", "--config", str(cfg)])
    assert r.exit_code == 1
    lines = r.stdout.splitlines()
    assert lines[0].startswith("FAIL positioner (dynamixel): the positioner (dynamixel, bus.port): serial port")
    assert lines[1].startswith("FAIL photometer (t10a): the photometer (t10a, photometer.port): ")


def test_a_scan_names_the_device_and_key_of_a_missing_port(tmp_path):
    cfg = tmp_path / "rig.toml"
    cfg.write_text(f'[bus]\nport = "{tmp_path}/gone"\n')
    db = tmp_path / "runs.sqlite"
    r = runner.invoke(app, ["scan", "--config", str(cfg), "--db", str(db)])
    assert r.exit_code == 2
    assert f"the positioner (dynamixel, bus.port): serial port {tmp_path}/gone does not exist" in r.stderr
    r = runner.invoke(app, ["ping", "--config", str(cfg)])
    assert r.exit_code == 2 and f"the servo bus (bus.port of {cfg})" in r.stderr


def test_the_bus_is_written_once(tmp_path):
    cfg = from_dict({"bus": {"port": "/dev/ttyACM0", "baud": 57600}})
    assert (cfg.axes.azimuth.port, cfg.axes.elevation.port) == ("/dev/ttyACM0", "/dev/ttyACM0")
    assert cfg.axes.azimuth.baud == cfg.axes.elevation.baud == 57600
    assert cfg.axes.azimuth.id == 1 and cfg.axes.elevation.id == 2  # the axes keep their own defaults
    p = tmp_path / "rig.toml"
    p.write_text('[bus]\nport = "/dev/ttyACM0"\n[axes.elevation]\nport = "/dev/ttyACM1"\n')
    r = runner.invoke(app, ["config", "check", str(p)])
    assert r.exit_code == 2 and f"{p}:4: axes.elevation.port: the servo bus's port is [bus] port" in r.stderr
    p.write_text("[bus]\nbaud = 12345\n")
    r = runner.invoke(app, ["config", "check", str(p)])
    assert r.exit_code == 2 and "bus.baud" in r.stderr
    # the template uses [bus], and a config without it hashes as before the section existed
    example = tmp_path / "example.toml"
    example.write_text(runner.invoke(app, ["config", "example"]).stdout)
    assert load(example)[0].bus is not None
    assert "bus" not in from_dict({"bus": {"port": "/dev/ttyACM0"}}).as_dict()  # in the axes' ports only


def test_config_check_judges_the_near_field(tmp_path):
    p = tmp_path / "rig.toml"
    p.write_text("[arm]\ndistance_m = 1.0\n[luminaire]\nluminous_diameter_m = 0.6\n")
    r = runner.invoke(app, ["config", "check", str(p)])
    assert r.exit_code == 0 and "[near_field]" in r.stderr and "measure at 3 m or more" in r.stderr
    assert runner.invoke(app, ["config", "check", str(p), "--strict"]).exit_code == 2
    p.write_text("[arm]\ndistance_m = 4.0\n[luminaire]\nluminous_diameter_m = 0.6\n")
    r = runner.invoke(app, ["config", "check", str(p), "--strict"])
    assert r.exit_code == 0 and r.stderr == ""
    p.write_text("[arm]\ndistance_m = 1.0\n")
    r = runner.invoke(app, ["config", "check", str(p)])
    assert r.exit_code == 0 and "no luminous dimensions, so the near field cannot be judged" in r.stderr

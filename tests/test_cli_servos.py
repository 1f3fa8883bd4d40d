"""`rig sim serve`, `rig ping`, `rig home` and `rig jog` as a user runs them: real processes on a pty."""

import json
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from goniorig.cli import app

RIG = [sys.executable, "-m", "goniorig"]
runner = CliRunner()

#: real `rig sim serve` processes on ptys and 127.0.0.1 (issue 22: the wire lane)
pytestmark = pytest.mark.wire


@pytest.fixture(scope="module")
def served():
    proc = subprocess.Popen(
        [*RIG, "sim", "serve", "--speedup", "20"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        line = proc.stdout.readline()
        ports = json.loads(line)
        yield proc, ports
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        proc.stdout.close()
        proc.stderr.close()


def test_serve_prints_a_port_map_first(served):
    _, ports = served
    assert set(ports) == {"dynamixel", "t10a", "lux_rtu", "sdm_rtu", "relay_rtu", "modbus_tcp", "cl200a"}
    for key in ("dynamixel", "t10a", "lux_rtu", "sdm_rtu", "relay_rtu", "cl200a"):
        assert Path(ports[key]).exists()
    host, port = ports["modbus_tcp"].split(":")
    assert host == "127.0.0.1" and int(port) > 0


def test_ping_lists_both_servos(served):
    _, ports = served
    r = runner.invoke(app, ["ping", "--port", ports["dynamixel"], "--json"])
    assert r.exit_code == 0, r.output
    found = json.loads(r.stdout)
    assert [(s["id"], s["model"], s["model_name"]) for s in found] == [(1, 1020, "XM430-W350"), (2, 1020, "XM430-W350")]


def test_jog_and_home(served):
    _, ports = served
    r = runner.invoke(app, ["jog", "--axis", "el", "--deg", "30", "--port", ports["dynamixel"]])
    assert r.exit_code == 0, r.output
    assert abs(float(r.stdout.split()[1].rstrip("°")) - 30.0) <= 0.2
    r = runner.invoke(app, ["home", "--port", ports["dynamixel"]])
    assert r.exit_code == 0, r.output


@pytest.mark.parametrize(
    ("args", "code", "message"),
    [
        (["jog", "--axis", "el", "--deg", "200"], 2, "elevation: target 200.0° is outside the soft limits"),
        (["jog", "--axis", "x", "--deg", "2"], 2, "--axis must be az or el"),
        (["jog", "--axis", "az", "--deg", "5", "--az-id", "7"], 1, "servo 7: ping: no reply"),
        (["jog", "--axis", "az", "--deg", "5", "--az-id", "300"], 2, "servo ID 300 is outside 0–252"),
        (["ping", "--baud", "57600"], 1, "no servo answered"),
        (["ping", "--baud", "12345"], 2, "baud 12345 is not supported"),
    ],
)
def test_bad_usage_and_absent_devices(served, args, code, message):
    _, ports = served
    r = runner.invoke(app, [*args, "--port", ports["dynamixel"]])
    assert r.exit_code == code, r.output
    assert message in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_bad_port_exits_2():
    r = runner.invoke(app, ["home", "--port", "/dev/does-not-exist"])
    assert r.exit_code == 2
    assert "serial port /dev/does-not-exist does not exist" in r.stderr


def test_serve_stops_on_sigterm_and_sigint():
    for sig in (signal.SIGTERM, signal.SIGINT):
        proc = subprocess.Popen([*RIG, "sim", "serve"], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        try:
            json.loads(proc.stdout.readline())
            proc.send_signal(sig)
            assert proc.wait(timeout=10) == 0
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
            proc.stdout.close()


def _lux_truth_band():
    # the served world: spot 1000 lm, s = 8, meter at nadir 1 m away: I0 = 1000·9/(2π) cd, +3 % warm-up
    i0 = 1000 * 9 / (2 * 3.141592653589793)
    return i0 * 0.97, i0 * 1.04


@pytest.mark.parametrize(
    ("args", "key"),
    [
        (["--photometer", "t10a", "--count", "3"], "t10a"),
        (["--photometer", "modbus-lux", "--count", "2"], "lux_rtu"),
        (["--photometer", "modbus-lux", "--unit", "1"], "modbus_tcp"),
        (["--photometer", "cl200a", "--count", "2"], "cl200a"),
    ],
)
def test_read_photometers_match_the_world(served, args, key):
    _, ports = served
    r = runner.invoke(app, ["read", *args, "--port", ports[key], "--json"])
    assert r.exit_code == 0, r.output
    rows = [json.loads(line) for line in r.stdout.splitlines()]
    lo, hi = _lux_truth_band()
    assert rows and all(row["ok"] and lo < row["lux"] < hi for row in rows)
    if key == "cl200a":  # the chroma meter adds the colour of the same measurement
        assert all(row["colour"]["cct_k"] == pytest.approx(4000, abs=40) for row in rows)


@pytest.mark.parametrize(("key", "unit"), [("sdm_rtu", "1"), ("modbus_tcp", "2")])
def test_read_power_matches_the_world(served, key, unit):
    _, ports = served
    r = runner.invoke(app, ["read", "--power", "sdm120", "--unit", unit, "--port", ports[key], "--json"])
    assert r.exit_code == 0, r.output
    row = json.loads(r.stdout)
    assert 12.0 <= row["power_w"] <= 12.0 * 1.021  # 12 W stable, 2 % high at switch-on
    assert row["voltage_v"] == pytest.approx(230.0) and row["power_factor"] == pytest.approx(0.95)


@pytest.mark.parametrize(
    ("args", "code", "message"),
    [
        (["--photometer", "x"], 2, "--photometer must be t10a or modbus-lux"),
        ([], 2, "give exactly one of"),
        (["--photometer", "modbus-lux", "--map", "nope"], 2, "unknown lux register map 'nope'"),
        (["--power", "sdm120", "--unit", "9"], 1, "Modbus unit 9 on 127.0.0.1"),
    ],
)
def test_read_bad_usage(served, args, code, message):
    _, ports = served
    r = runner.invoke(app, ["read", *args, "--port", ports["modbus_tcp"]])
    assert r.exit_code == code, r.output
    assert message in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_read_absent_port():
    r = runner.invoke(app, ["read", "--photometer", "t10a", "--port", "/dev/nothing-here"])
    assert r.exit_code == 2 and "cannot open T-10A port /dev/nothing-here" in r.stderr


def test_jog_and_home_take_the_axes_from_a_config(served, tmp_path):
    _, ports = served
    cfg = tmp_path / "rig.toml"
    port = ports["dynamixel"]
    cfg.write_text(f'[axes.azimuth]\nport = "{port}"\n[axes.elevation]\nport = "{port}"\nlimits_deg = [0.0, 60.0]\n')
    r = runner.invoke(app, ["jog", "--axis", "el", "--deg", "70", "--config", str(cfg)])
    assert r.exit_code == 2 and "elevation: target 70.0° is outside the soft limits 0.0° to 60.0°" in r.stderr
    r = runner.invoke(app, ["jog", "--axis", "el", "--deg", "20", "--config", str(cfg)])
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["home", "--config", str(cfg)])
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["home"])
    assert r.exit_code == 2 and "give --port, or --config" in r.stderr

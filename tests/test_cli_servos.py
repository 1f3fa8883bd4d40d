"""`rig sim serve`, `rig ping`, `rig home` and `rig jog` as a user runs them: real processes on a pty."""

import json
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from rig.cli import app

RIG = [sys.executable, "-m", "rig"]
runner = CliRunner()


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
    assert set(ports) >= {"dynamixel"}
    assert Path(ports["dynamixel"]).exists()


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

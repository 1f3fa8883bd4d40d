"""Bad photometric files: one line `FILE:LINE: what is wrong`, exit 2, never a traceback."""

import os
import re
import tempfile
from pathlib import Path

import pytest
from analytic import spot
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from goniorig.cli import app
from goniorig.design.figures import summary
from goniorig.errors import ParseError, RigError
from goniorig.outputs.formats import ies_text, ldt_text, read_distribution
from goniorig.outputs.formats._text import MAX_BYTES
from goniorig.photometry.distribution import Symmetry

runner = CliRunner()
GOOD_IES = ies_text(spot(4, Symmetry.BILATERAL, a=0.2), "2002")
GOOD_LDT = ldt_text(spot(4, Symmetry.QUADRANT, a=0.2))


def _write(tmp_path, name, data):
    p = tmp_path / name
    p.write_bytes(data if isinstance(data, bytes) else data.encode("latin-1"))
    return p


def _ies_lines():
    return GOOD_IES.split("\r\n")


def _numeric_start(lines):
    return next(i for i, line in enumerate(lines) if line.startswith("TILT")) + 1


def _mutate_ies(kind):
    lines = _ies_lines()
    k = _numeric_start(lines)
    if kind == "truncated":
        return "\r\n".join(lines[: k + 8]), r"file ends early"
    if kind == "counts":
        first = lines[k].split()
        first[3] = str(int(first[3]) - 1)  # one vertical angle fewer than the data has
        lines[k] = " ".join(first)
        return "\r\n".join(lines), r"(must ascend|do not match|values after)"
    if kind == "non_numeric":
        row = lines[k + 5].split()
        row[2] = "12.x5"
        lines[k + 5] = " ".join(row)
        return "\r\n".join(lines), r"expected a number for \w+.*got '12\.x5'"
    if kind == "negative_angle":
        row = lines[k + 2].split()
        row[0] = "-5"
        lines[k + 2] = " ".join(row)
        return "\r\n".join(lines), r"vertical angle -5 is negative"
    if kind in ("type_b", "type_a"):
        first = lines[k].split()
        first[5] = "2" if kind == "type_b" else "3"
        lines[k] = " ".join(first)
        # a Type C file's angles relabelled Type B or A: its C angles to 360° are out of their range
        return "\r\n".join(lines), r"angle \S+ is out of range for Type [AB] \(±(90|180)°\)"
    raise AssertionError(kind)


@pytest.mark.parametrize("kind", ["truncated", "counts", "non_numeric", "negative_angle", "type_b", "type_a"])
def test_bad_ies_exits_2_with_file_and_line(tmp_path, kind):
    text, pattern = _mutate_ies(kind)
    p = _write(tmp_path, "bad.ies", text)
    before = p.read_bytes()
    r = runner.invoke(app, ["integrate", str(p)])
    assert r.exit_code == 2, r.output
    msg = r.stderr.strip()
    assert "Traceback" not in r.output and len(msg.splitlines()) == 1
    assert re.match(rf"rig: {re.escape(str(p))}:\d+: ", msg), msg
    assert re.search(pattern, msg), msg
    assert p.read_bytes() == before


def _mutate_ldt(kind):
    lines = GOOD_LDT.split("\r\n")
    if kind == "truncated":
        return "\r\n".join(lines[:60]), r"file ends early"
    if kind == "counts":
        lines[5] = str(int(lines[5]) + 1)  # Ng one more than the data
        return "\r\n".join(lines), r"(file ends early|must ascend)"
    if kind == "non_numeric":
        lines[50] = "abc"
        return "\r\n".join(lines), r"got 'abc'"
    if kind == "negative_angle":
        lines[42 + 24] = "-5"  # first gamma angle after the 24 C angles
        return "\r\n".join(lines), r"gamma angle -5 is negative"
    if kind == "bad_isym":
        lines[2] = "7"
        return "\r\n".join(lines), r"Isym must be 0–4"
    raise AssertionError(kind)


@pytest.mark.parametrize("kind", ["truncated", "counts", "non_numeric", "negative_angle", "bad_isym"])
def test_bad_ldt_exits_2_with_file_and_line(tmp_path, kind):
    text, pattern = _mutate_ldt(kind)
    p = _write(tmp_path, "bad.ldt", text)
    r = runner.invoke(app, ["integrate", str(p)])
    assert r.exit_code == 2, r.output
    msg = r.stderr.strip()
    assert re.match(rf"rig: {re.escape(str(p))}:\d+: ", msg), msg
    assert re.search(pattern, msg), msg


@pytest.mark.parametrize("name", ["bin.ies", "bin.ldt"])
def test_binary_file_is_refused(tmp_path, name):
    p = _write(tmp_path, name, b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR" + os.urandom(64))
    r = runner.invoke(app, ["integrate", str(p)])
    assert r.exit_code == 2
    assert re.match(rf"rig: {re.escape(str(p))}:\d+: binary data", r.stderr)


def test_huge_file_refused_before_reading(tmp_path):
    p = tmp_path / "huge.ies"
    with open(p, "wb") as f:
        f.truncate(MAX_BYTES + 1)  # sparse: nothing is read or written
    with pytest.raises(ParseError, match="refused"):
        read_distribution(p)


def test_missing_file_and_directory(tmp_path):
    r = runner.invoke(app, ["integrate", str(tmp_path / "nope.ies")])
    assert r.exit_code == 2 and "cannot read" in r.stderr
    d = tmp_path / "dir.ies"
    d.mkdir()
    r = runner.invoke(app, ["integrate", str(d)])
    assert r.exit_code == 2 and "directory" in r.stderr


# ------------------------------------------------------------------ property test: mutated files

_GARBAGE = st.sampled_from(["", "x", "-1", "nan", "1e400", "0", "-0.5", "999999", "1,5", "TILT=NONE", "[MORE]", "\x00"])


@st.composite
def mutated(draw, text):
    lines = text.split("\r\n")
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(["delete", "duplicate", "replace_token", "replace_line", "truncate", "swap"]))
        i = draw(st.integers(0, max(0, len(lines) - 1)))
        if op == "delete" and len(lines) > 1:
            del lines[i]
        elif op == "duplicate":
            lines.insert(i, lines[i])
        elif op == "replace_token":
            toks = lines[i].split(" ")
            toks[draw(st.integers(0, len(toks) - 1))] = draw(_GARBAGE)
            lines[i] = " ".join(toks)
        elif op == "replace_line":
            lines[i] = draw(_GARBAGE)
        elif op == "truncate":
            lines = lines[: i + 1]
        elif op == "swap" and len(lines) > 1:
            j = draw(st.integers(0, len(lines) - 1))
            lines[i], lines[j] = lines[j], lines[i]
    return "\r\n".join(lines)


@pytest.mark.parametrize(("suffix", "good"), [(".ies", GOOD_IES), (".ldt", GOOD_LDT)])
@settings(
    max_examples=int(os.environ.get("RIG_FUZZ_EXAMPLES", "150")),
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(data=st.data())
def test_mutated_files_raise_only_parse_errors(suffix, good, data):
    text = data.draw(mutated(good))
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / f"m{suffix}"
        p.write_bytes(text.encode("latin-1", "replace"))
        try:
            dist = read_distribution(p)
        except ParseError as exc:
            assert str(exc).startswith(str(p))
            return
        try:  # what parses must also integrate, or fail with a project error
            summary(dist)
        except RigError:
            pass


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["scan", "--grid"], "rig: Option '--grid' requires an argument. (see 'rig --help')"),
        (["bogus"], "rig: No such command 'bogus'. (see 'rig --help')"),
        (["units", "1", "lux"], "rig: Missing argument 'TO'. (see 'rig units --help')"),
        (["read", "--port", "x", "--photometer", "t10a", "--count", "0"], "rig: Invalid value for '--count'"),
    ],
)
@pytest.mark.wire  # a real `python -m goniorig` process
def test_usage_errors_are_one_line_and_exit_2(args, message):
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "goniorig", *args], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and r.stdout == ""
    assert len(r.stderr.strip().splitlines()) == 1 and r.stderr.startswith(message), r.stderr

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st
from typer.testing import CliRunner

from goniorig.cli import app
from goniorig.errors import UsageError
from goniorig.units import LUMENS_PER_WATT_555NM, convert, lookup, units_of

runner = CliRunner()
FT2 = 0.3048**2


@pytest.mark.parametrize(
    ("value", "src", "dst", "expected"),
    [
        (1, "footlambert", "nit", 1 / (math.pi * FT2)),  # 3.426 cd/m²
        (1, "stilb", "nit", 1e4),
        (1, "apostilb", "nit", 1 / math.pi),
        (1, "blondel", "apostilb", 1.0),
        (1000, "skot", "apostilb", 1.0),
        (1, "lambert", "stilb", 1 / math.pi),
        (1000, "glim", "footlambert", 1.0),
        (1, "phot", "lux", 1e4),
        (1, "footcandle", "lux", 1 / FT2),  # 10.764 lx
        (1, "candela", "cd", 1.0),
        (1, "watt555", "lumen", 683.0),
        (1, "lumen-hour", "talbot", 3600.0),
        (math.pi, "nit", "apostilb", math.pi**2),
    ],
)
def test_lecture_table(value, src, dst, expected):
    assert convert(value, src, dst) == pytest.approx(expected, rel=1e-12)


def test_683_lumens_per_watt():
    assert LUMENS_PER_WATT_555NM == 683.0


def test_aliases_and_case():
    assert lookup("fL") is lookup("foot-lambert") is lookup("FOOTLAMBERT")
    assert lookup("cd/m2").name == "nit"


@given(
    st.floats(min_value=-1e12, max_value=1e12, allow_nan=False),
    st.sampled_from(units_of("luminance")),
    st.sampled_from(units_of("luminance")),
)
def test_round_trip(value, a, b):
    assert convert(convert(value, a, b), b, a) == pytest.approx(value, rel=1e-12, abs=1e-300)


def test_incompatible_dimensions_name_working_units():
    with pytest.raises(UsageError, match="luminance units: nit, stilb"):
        convert(1, "nit", "lux")


def test_cli_prints_four_significant_figures():
    r = runner.invoke(app, ["units", "1", "footlambert", "nit"])
    assert r.exit_code == 0
    assert r.stdout.strip() == "3.426"


@pytest.mark.parametrize("args", [["1", "furlong", "nit"], ["1", "nit", "lux"], ["abc", "nit", "lux"]])
def test_cli_bad_units_exit_2(args):
    r = runner.invoke(app, ["units", *args])
    assert r.exit_code == 2
    assert "Traceback" not in r.output


def test_cli_unknown_unit_message_lists_units():
    r = runner.invoke(app, ["units", "1", "furlong", "nit"])
    assert "unknown unit 'furlong'" in r.stderr
    assert "footlambert" in r.stderr

"""Our IES and LDT readers and writers: hand-written files, robustness cases and round trips."""

import numpy as np
import pytest
from analytic import spot, spot_flux

from goniorig.errors import ParseError
from goniorig.outputs.formats import ies_text, ldt_text, read_distribution, read_ies, read_ldt
from goniorig.photometry.distribution import Symmetry
from goniorig.photometry.quantities import flux

LAMBERT_2002 = """IESNA:LM-63-2002
[TEST] GONIO-TEST-001
[TESTLAB] Example DIY lab
[ISSUEDATE] 2024-01-01
[MANUFAC] Example Manufacturer
[LUMCAT] EX-1
[LUMINAIRE] Synthetic cos^1 luminaire
[LAMP] LED module
TILT=NONE
1 -1 1.0 37 1 1 2 0.100 0.100 0.000
1.0 1 10.0
{angles}
0.000
{values}
"""


def _lambert_text(sep=" ", eol="\r\n"):
    g = np.arange(0, 181, 5.0)
    v = np.where(g <= 90, 1000 * np.cos(np.radians(np.minimum(g, 90))), 0.0)
    v[g >= 90] = 0
    text = LAMBERT_2002.format(angles=sep.join(f"{a:.3f}" for a in g), values=sep.join(f"{x:.3f}" for x in v))
    return text.replace("\n", eol)


def write(tmp_path, name, text):
    p = tmp_path / name
    p.write_bytes(text.encode("latin-1"))
    return p


def test_hand_written_lambert_2002(tmp_path):
    d = read_ies(write(tmp_path, "lambert_2002.ies", _lambert_text()))
    assert d.symmetry is Symmetry.AXIAL
    assert d.absolute and d.input_watts == 10.0
    assert d.keywords["TESTLAB"] == "Example DIY lab"
    assert flux(d).flux_lm == pytest.approx(np.pi * 1000, rel=1e-4)


@pytest.mark.parametrize(("sep", "eol"), [(",", "\r\n"), (", ", "\n"), ("  ", "\r")])
def test_ies_delimiters_and_line_ends(tmp_path, sep, eol):
    d = read_ies(write(tmp_path, "x.ies", _lambert_text(sep, eol)))
    assert d.cd.shape == (1, 37)
    assert d.cd[0, 1] == pytest.approx(996.195)


def test_ies_tilt_include_more_and_user_keywords(tmp_path):
    text = _lambert_text().replace(
        "[LAMP] LED module\r\nTILT=NONE\r\n",
        "[LAMP] LED module\r\n[MORE] second line\r\n[_SERIAL] 42\r\n"
        "TILT=INCLUDE\r\n1\r\n3\r\n0 45 90\r\n1.0 0.9 0.8\r\n",
    )
    d = read_ies(write(tmp_path, "tilt.ies", text))
    assert d.keywords["LAMP"] == "LED module\nsecond line"
    assert d.keywords["_SERIAL"] == "42"
    assert d.extra["tilt"] == {"geometry": 1, "angles": [0, 45, 90], "factors": [1.0, 0.9, 0.8]}


def _tilted(block: str) -> str:
    return _lambert_text().replace("TILT=NONE\r\n", block)


def test_ies_tilt_multipliers_are_applied_at_the_photometered_orientation(tmp_path):
    """Issue 29: TILT=INCLUDE data were parsed and never applied. A table whose factor at 0° (the
    luminaire as photometered) is 0.8 scales the intensities by 0.8; one normalised there changes
    nothing; writing the file back keeps the table, normalised, so a second read applies nothing."""
    plain = read_ies(write(tmp_path, "plain.ies", _lambert_text()))
    d = read_ies(write(tmp_path, "t.ies", _tilted("TILT=INCLUDE\r\n1\r\n3\r\n-10 0 90\r\n0.9 0.8 0.4\r\n")))
    assert d.cd == pytest.approx(0.8 * plain.cd)
    again = read_ies(write(tmp_path, "again.ies", ies_text(d)))
    assert again.cd == pytest.approx(d.cd, rel=1e-6)
    assert again.extra["tilt"]["factors"] == pytest.approx([0.9 / 0.8, 1.0, 0.5])
    one = read_ies(write(tmp_path, "one.ies", _tilted("TILT=INCLUDE\r\n1\r\n2\r\n0 90\r\n1 0.5\r\n")))
    assert one.cd == pytest.approx(plain.cd)
    from goniorig.outputs.formats.ies import ies_text_ab  # a Type B file of it keeps the block too

    b = read_ies(write(tmp_path, "b.ies", ies_text_ab(d, "B", 5.0)))
    assert b.extra["tilt"]["factors"] == pytest.approx([0.9 / 0.8, 1.0, 0.5])
    assert flux(b).flux_lm == pytest.approx(flux(d).flux_lm, rel=0.01)


@pytest.mark.parametrize(
    ("block", "message"),
    [
        ("TILT=INCLUDE\r\n1\r\n2\r\n10 90\r\n1 0.5\r\n", "do not reach 0°"),
        ("TILT=INCLUDE\r\n1\r\n2\r\n0 0\r\n1 0.5\r\n", "must ascend"),
        ("TILT=INCLUDE\r\n1\r\n2\r\n0 90\r\n1 -0.5\r\n", "must be positive"),
        ("TILT=lamp.tlt\r\n", "separate tilt file, which is not read"),
    ],
)
def test_ies_tilt_data_that_cannot_be_applied_are_refused(tmp_path, block, message):
    with pytest.raises(ParseError, match=message):
        read_ies(write(tmp_path, "bad.ies", _tilted(block)))


def test_ies_multiplier_and_relative_photometry(tmp_path):
    text = _lambert_text().replace("1 -1 1.0 37", "2 1500 2.5 37")
    d = read_ies(write(tmp_path, "rel.ies", text))
    assert d.lamp_lumens == 3000.0
    assert d.cd[0, 0] == pytest.approx(2500.0)


def test_ies_1986_without_version_line(tmp_path):
    text = _lambert_text().split("\r\n", 1)[1].replace("[TEST] ", "TEST ")
    d = read_ies(write(tmp_path, "old.ies", text))
    assert d.extra["version"] == "1986"


def _ies_grid(h_angles, rows, v_angles):
    head = "IESNA:LM-63-1995\r\n[TEST] t\r\nTILT=NONE\r\n"
    rec = f"1 -1 1 {len(v_angles)} {len(h_angles)} 1 2 0 0 0\r\n1 1 0\r\n"
    body = " ".join(map(str, v_angles)) + "\r\n" + " ".join(map(str, h_angles)) + "\r\n"
    body += "\r\n".join(" ".join(f"{x:.4f}" for x in r) for r in rows) + "\r\n"
    return head + rec + body


@pytest.mark.parametrize(
    ("h", "symmetry"),
    [
        ([0, 45, 90], Symmetry.QUADRANT),
        ([0, 90, 180], Symmetry.BILATERAL),
        ([90, 180, 270], Symmetry.BILATERAL90),
        ([0, 90, 180, 270, 360], Symmetry.NONE),
        ([0, 120, 240], Symmetry.NONE),
    ],
)
def test_ies_horizontal_symmetries(tmp_path, h, symmetry):
    g = [0, 30, 60, 90]
    rows = [[100, 80, 50, 0] for _ in h]
    d = read_ies(write(tmp_path, "s.ies", _ies_grid(h, rows, g)))
    assert d.symmetry is symmetry
    c, v = d.expanded()
    assert c[0] == 0 and c[-1] < 360 and np.all(v[:, 0] == 100)


def test_ies_360_duplicate_plane_is_merged(tmp_path):
    d = read_ies(write(tmp_path, "dup.ies", _ies_grid([0, 90, 180, 270, 360], [[1, 1]] * 5, [0, 90])))
    c, _ = d.expanded()
    assert list(c) == [0, 90, 180, 270]


def test_ies_90_270_form_expands_mirrored(tmp_path):
    rows = [[10, 1], [20, 2], [30, 3]]  # C90, C180, C270
    d = read_ies(write(tmp_path, "b90.ies", _ies_grid([90, 180, 270], rows, [0, 90])))
    c, v = d.expanded()
    planes = dict(zip(c.tolist(), v[:, 0].tolist(), strict=True))
    assert planes[180] == 20 and planes[0] == 20  # I(0) = I(180 − 0)
    assert planes[90] == 10 and planes[270] == 30


LDT_SPOT_ISYM4 = [
    "Example Manufacturer / synthetic",
    "3",
    "4",
    "24",
    "15",
    "37",
    "5",
    "GONIO-TEST-001",
    "Synthetic luminaire",
    "EX-1",
    "spot.ldt",
    "2024-01-01 / tester",
    "100",
    "100",
    "50",
    "100",
    "100",
    "0",
    "0",
    "0",
    "0",
    "100.0",
    "100.0",
    "1.0",
    "0.0",
    "1",
    "1",
    "LED module",
    "2513.3",
    "4000K",
    "1B",
    "10.0",
    *["0.5"] * 10,
]


def _ldt_lines(isym=4, n_lamps="1", c_step=15, values=None):
    g = np.arange(0, 181, 5.0)
    c = np.arange(0, 360, c_step)
    head = list(LDT_SPOT_ISYM4)
    head[2] = str(isym)
    head[3] = str(c.size)
    head[26] = n_lamps
    n_stored = {0: c.size, 1: 1, 2: c.size // 2 + 1, 3: c.size // 2 + 1, 4: c.size // 4 + 1}[isym]
    if values is None:
        i = np.where(g < 90, 2000 * np.cos(np.radians(np.minimum(g, 90))) ** 4, 0.0) * 1000 / 2513.3
        values = np.tile(i, (n_stored, 1))
    return head + [f"{x:g}" for x in c] + [f"{x:g}" for x in g] + [f"{x:.4f}" for x in values.ravel()]


@pytest.mark.parametrize("isym", [0, 1, 2, 3, 4])
def test_ldt_every_isym(tmp_path, isym):
    d = read_ldt(write(tmp_path, "spot.ldt", "\r\n".join(_ldt_lines(isym)) + "\r\n"))
    assert d.cd[0, 0] == pytest.approx(2000.0, rel=1e-6)
    assert flux(d).flux_lm == pytest.approx(spot_flux(4, 2000.0), rel=5e-4)


def test_ldt_isym3_plane_order(tmp_path):
    # stored C270, C285, …, C345, C0, …, C90: give each plane its own value to follow it
    c_stored = [270, 285, 300, 315, 330, 345, 0, 15, 30, 45, 60, 75, 90]
    vals = np.array([[100 + c] * 37 for c in c_stored], dtype=float)
    d = read_ldt(write(tmp_path, "i3.ldt", "\r\n".join(_ldt_lines(3, values=vals)) + "\r\n"))
    c, v = d.expanded()
    planes = dict(zip(c.tolist(), (v[:, 0] * 1000 / 2513.3 - 100).round(6).tolist(), strict=True))
    assert planes[0] == 0 and planes[90] == 90 and planes[270] == 270
    assert planes[180] == 0  # mirror of C0 about the C90–C270 plane
    assert planes[120] == 60 and planes[345] == 345


def test_ldt_absolute_photometry_and_lf_line_ends(tmp_path):
    d = read_ldt(write(tmp_path, "abs.ldt", "\n".join(_ldt_lines(n_lamps="-1")) + "\n"))
    assert d.absolute
    assert d.cd[0, 0] == pytest.approx(2000.0, rel=1e-6)


def test_ldt_ityp0_and_two_lamp_sets(tmp_path):
    lines = _ldt_lines()
    lines[1] = "0"
    lines[25] = "2"
    lines[32:32] = ["2", "second lamp", "100", "3000K", "1A", "5"]
    d = read_ldt(write(tmp_path, "two.ldt", "\r\n".join(lines) + "\r\n"))
    assert len(d.extra["lamp_sets"]) == 2
    assert d.lamp_lumens == 2513.3  # intensities refer to the first set


def test_ldt_several_values_per_line_in_the_data_block(tmp_path):
    lines = _ldt_lines()
    head, rest = lines[:42], lines[42:]
    packed = [" ".join(rest[k : k + 7]) for k in range(0, len(rest), 7)]
    d = read_ldt(write(tmp_path, "packed.ldt", "\r\n".join(head + packed) + "\r\n"))
    assert d.cd.shape == (7, 37)


def test_ldt_several_values_on_a_header_line_is_refused_naming_the_line(tmp_path):
    lines = _ldt_lines()
    lines[12] = "100 100"
    with pytest.raises(ParseError, match=r"bad\.ldt:13: expected one number"):
        read_ldt(write(tmp_path, "bad.ldt", "\r\n".join(lines) + "\r\n"))


def test_ldt_decimal_commas(tmp_path):
    lines = _ldt_lines()
    lines[28] = "2513,3"
    assert read_ldt(write(tmp_path, "comma.ldt", "\r\n".join(lines) + "\r\n")).lamp_lumens == 2513.3


# ------------------------------------------------------------------ round trips through our own writer

ALL = list(Symmetry)


@pytest.mark.parametrize("symmetry", ALL)
@pytest.mark.parametrize("version", ["2002", "2019"])
def test_ies_round_trip(tmp_path, symmetry, version):
    d = spot(8, symmetry, a=0.3, input_watts=12.5, keywords={"TEST": "rt", "LUMINAIRE": "Spot"})
    p = tmp_path / "rt.ies"
    p.write_text(ies_text(d, version), newline="")
    back = read_ies(p)
    c0, v0 = d.expanded()
    c1, v1 = back.expanded()
    np.testing.assert_allclose(c1, c0)
    np.testing.assert_allclose(v1, v0, atol=5e-4)
    assert back.input_watts == 12.5
    assert back.keywords["LUMINAIRE"] == "Spot"
    assert back.extra["version"] == version
    text = p.read_bytes()
    assert b"\r\n" in text and max(len(line) for line in text.split(b"\r\n")) < 256


@pytest.mark.parametrize("symmetry", ALL)
def test_ldt_round_trip(tmp_path, symmetry):
    d = spot(8, symmetry, a=0.3, input_watts=12.5)
    p = tmp_path / "rt.ldt"
    p.write_text(ldt_text(d), newline="")
    back = read_ldt(p)
    c0, v0 = d.expanded()
    c1, v1 = back.expanded()
    np.testing.assert_allclose(c1, c0)
    np.testing.assert_allclose(v1, v0, rtol=2e-6, atol=1e-3)
    assert back.absolute and back.extra["isym"] != 3
    assert flux(back).flux_lm == pytest.approx(flux(d).flux_lm, rel=1e-6)


def test_read_distribution_dispatch(tmp_path):
    with pytest.raises(ParseError, match="unknown file type"):
        read_distribution(write(tmp_path, "x.txt", "hello"))


def test_a_reader_registered_from_a_test_serves_the_cli(tmp_path):
    """A new format is a registry entry: here a two-column table of γ and cd (rotationally symmetric)."""
    import json

    import numpy as np
    from typer.testing import CliRunner

    from goniorig.cli import app
    from goniorig.outputs.formats import READERS
    from goniorig.photometry.distribution import Distribution, Symmetry

    def read_table(path):
        g, cd = np.loadtxt(path, unpack=True)
        return Distribution(np.array([0.0]), g, cd[None, :], Symmetry.AXIAL)

    p = tmp_path / "lambert.cdt"
    g = np.arange(0.0, 180.1, 5.0)
    np.savetxt(p, np.column_stack([g, np.clip(np.cos(np.radians(g)), 0, None) * 1000 / np.pi]))
    READERS[".cdt"] = read_table
    try:
        r = CliRunner().invoke(app, ["integrate", str(p), "--json"])
        assert r.exit_code == 0, r.output
        assert json.loads(r.stdout)["flux_lm"] == pytest.approx(1000.0, rel=1e-3)
    finally:
        READERS.pop(".cdt")
    r = CliRunner().invoke(app, ["integrate", str(p)])
    assert r.exit_code == 2 and "unknown file type '.cdt'" in r.stderr

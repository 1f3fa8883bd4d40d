"""Type B and Type A photometry (issue 13): the rotations of LM-75, flux in each system's own angles,
IES files of photometric types 2 and 3 read, integrated and written.

The analytic truth: a Warn spot I = I0 cosˢ(δ) about an axis, δ the angle from it, has the flux
2π I0 / (s + 1) in any coordinates (a rotation keeps the solid angle), for axes anywhere on the
lower hemisphere."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from goniorig.design.figures import summary
from goniorig.outputs.formats import read_distribution
from goniorig.outputs.formats.ies import ies_text_ab
from goniorig.photometry.distribution import Distribution, Symmetry
from goniorig.photometry.quantities import flux
from goniorig.photometry.systems import flux_hv, from_c, resample_to_c, to_c


def direction(c, g):
    c, g = np.radians(c), np.radians(g)
    return np.stack([np.sin(g) * np.cos(c), np.sin(g) * np.sin(c), -np.cos(g)], axis=-1)


def warn(c, g, s: float, axis=(0.0, 0.0), i0: float = 1000.0):
    """I0 cosˢ of the angle from ``axis`` (C, γ), 0 beyond 90° from it."""
    cos_d = direction(c, g) @ direction(*axis)
    return i0 * np.clip(cos_d, 0.0, None) ** s


@given(st.floats(0.0, 360.0), st.floats(0.0, 180.0), st.sampled_from(["B", "A"]))
def test_the_rotations_invert_each_other(c, g, system):
    h, v = from_c(system, c, g)
    c2, g2 = to_c(system, h, v)
    assert np.allclose(direction(c2, g2), direction(c, g), atol=1e-9)  # the same direction


def test_the_axes_are_the_stated_ones():
    assert np.allclose(to_c("B", 0.0, 0.0)[1], 0.0)  # the photometric axis is the nadir
    assert np.allclose(to_c("B", 90.0, 0.0), (90.0, 90.0))  # H = 90°: the polar axis, C90 horizontal
    assert np.allclose(to_c("B", 0.0, 30.0), (0.0, 30.0))  # V tilts toward C0
    assert np.allclose(to_c("A", 30.0, 0.0), (90.0, 30.0))  # A turns toward C90
    assert np.allclose(to_c("A", 0.0, 90.0), (0.0, 90.0))  # α = 90°: the polar axis, C0 horizontal


@pytest.mark.parametrize("system", ["B", "A"])
@pytest.mark.parametrize("s,axis", [(1, (0.0, 0.0)), (8, (0.0, 0.0)), (30, (0.0, 0.0)), (12, (35.0, 25.0))])
def test_the_flux_is_the_same_in_every_system(system, s, axis):
    """Sampled on a 2.5° grid of the system's own angles over the hemisphere in front, integrated
    there: within 0.05 % of 2π I0/(s + 1). (A floodlight-like beam: s = 12 aimed 25° off the axis
    toward C35.)"""
    ang = np.arange(-90.0, 90.0 + 1e-9, 2.5)
    hh, vv = np.meshgrid(ang, ang, indexing="ij")
    cd = warn(*to_c(system, hh, vv), s, axis)
    truth = 2 * math.pi * 1000.0 / (s + 1)
    if axis != (0.0, 0.0):  # a tilted beam reaches past the front hemisphere: integrate the sphere
        lon = np.arange(-180.0, 180.0 + 1e-9, 2.5)
        hh, vv = np.meshgrid(ang, lon, indexing="ij") if system == "B" else np.meshgrid(lon, ang, indexing="ij")
        cd = warn(*to_c(system, hh, vv), s, axis)
        h, v = (ang, lon) if system == "B" else (lon, ang)
        assert flux_hv(system, h, v, cd) == pytest.approx(truth, rel=5e-4)
        return
    assert flux_hv(system, ang, ang, cd) == pytest.approx(truth, rel=5e-4)


def test_a_floodlight_converted_to_c_keeps_its_flux():
    """A Type B grid resampled onto C-γ (2.5°) and integrated there: the flux within 0.2 %."""
    ang = np.arange(-90.0, 90.0 + 1e-9, 2.5)
    hh, vv = np.meshgrid(ang, ang, indexing="ij")
    cd = warn(*to_c("B", hh, vv), 20, (0.0, 20.0))  # aimed 20° toward C0, as a tilted floodlight
    c = np.arange(0.0, 360.0 - 1e-9, 2.5)
    g = np.arange(0.0, 180.0 + 1e-9, 2.5)
    dist = Distribution(c, g, resample_to_c("B", ang, ang, cd, c, g), Symmetry.NONE)
    assert flux(dist).flux_lm == pytest.approx(2 * math.pi * 1000.0 / 21, rel=2e-3)


def _c_distribution(s: float, axis) -> Distribution:
    c = np.arange(0.0, 360.0 - 1e-9, 2.5)
    g = np.arange(0.0, 180.0 + 1e-9, 2.5)
    cc, gg = np.meshgrid(c, g, indexing="ij")
    return Distribution(c, g, warn(cc, gg, s, axis), Symmetry.NONE, keywords={"TEST": "t", "MANUFAC": "m"})


@pytest.mark.parametrize("system", ["B", "A"])
def test_a_type_b_or_a_file_round_trips_and_is_integrated_in_its_own_angles(tmp_path, system):
    dist = _c_distribution(15, (90.0, 20.0))  # aimed 20° toward C90: asymmetric in both systems
    path = tmp_path / f"flood_{system}.ies"
    path.write_text(ies_text_ab(dist, system, 2.5), newline="")
    lines = path.read_text().splitlines()
    assert lines[0] == "IES:LM-63-2019"
    first = lines[lines.index("TILT=NONE") + 1].split()
    assert first[5] == ("2" if system == "B" else "3") and first[3] == first[4] == "73"
    back = read_distribution(path)
    native = back.extra["native"]
    assert native["system"] == system and len(native["horizontal"]) == len(native["vertical"]) == 73
    out = summary(back)
    truth = 2 * math.pi * 1000.0 / 16
    assert out["photometric_system"] == system
    assert out["flux_lm"] == pytest.approx(truth, rel=5e-4)  # in the file's own angles
    assert out["flux_u_lm"] < 0.01 * truth
    assert flux(back).flux_lm == pytest.approx(truth, rel=3e-3)  # and after resampling onto C-γ
    assert back.cd.max() == pytest.approx(1000.0, rel=2e-3)


def test_a_laterally_symmetric_type_b_file_is_mirrored(tmp_path):
    lines = [
        "IESNA:LM-63-2002",
        "[TEST] lateral",
        "[MANUFAC] t",
        "TILT=NONE",
        "1 -1 1 5 3 2 2 0 0 0",
        "1 1 0",
        "-90 -45 0 45 90",
        "0 45 90",
        "0 500 1000 500 0",
        "0 350 700 350 0",
        "0 0 0 0 0",
    ]
    path = tmp_path / "lat.ies"
    path.write_text("\n".join(lines) + "\n")
    d = read_distribution(path)
    assert d.extra["native"]["horizontal"] == [-90.0, -45.0, 0.0, 45.0, 90.0]
    cd = np.array(d.extra["native"]["cd"])
    assert np.allclose(cd[0], cd[-1]) and np.allclose(cd[1], cd[3])


@pytest.mark.parametrize(
    "angles,message",
    [
        ("-90 -45 0 45 90\n0 45 100", "out of range for Type B"),
        ("-90 -45 0 45 90\n0 90 45", "must ascend"),
        ("-90 -45 0 45 90\n10 45 90", "must start at 0"),
    ],
)
def test_bad_type_b_angles_are_named(tmp_path, angles, message):
    from goniorig.errors import ParseError

    text = "IESNA:LM-63-2002\n[TEST] x\nTILT=NONE\n1 -1 1 5 3 2 2 0 0 0\n1 1 0\n" + angles + "\n" + "1 " * 15 + "\n"
    path = tmp_path / "bad.ies"
    path.write_text(text)
    with pytest.raises(ParseError, match=message):
        read_distribution(path)


def test_photompy_reads_our_type_b_file(tmp_path):
    """photompy (an independent reader) reads the Type B file: photometric type 2, our angles and
    values. Its flux (total_optical_power) integrates every file as Type C, so it is not compared:
    it gives 91 lm for this beam of 2π·1000/16 = 393 lm; ours is checked against that truth above."""
    photompy = pytest.importorskip("photompy")
    dist = _c_distribution(15, (90.0, 20.0))
    path = tmp_path / "flood.ies"
    path.write_text(ies_text_ab(dist, "B", 2.5), newline="")
    theirs = photompy.IESFile.read(str(path)).photometry
    ours = read_distribution(path).extra["native"]
    assert int(theirs.photometric_type) == 2
    np.testing.assert_allclose(theirs.thetas, ours["vertical"])
    np.testing.assert_allclose(theirs.phis, ours["horizontal"])
    np.testing.assert_allclose(theirs.values, ours["cd"], rtol=1e-6, atol=1e-6)


def test_a_scan_of_a_simulated_floodlight_exports_a_type_b_file_with_its_flux(tmp_path, no_leaks):
    """The simulated rig given a Type B file (a floodlight aimed 20° toward C90), scanned in C-γ,
    exported as Type B: the exported file's own flux within 0.2 % of the run's, and the run's within
    its stated u of the simulator's truth."""
    from goniorig import api
    from goniorig.config import from_dict

    flood = tmp_path / "flood.ies"
    flood.write_text(ies_text_ab(_c_distribution(15, (90.0, 20.0)), "B", 2.5), newline="")
    cfg = from_dict(
        {
            "scan": {"grid": "10x5", "stabilisation": {"enabled": False}},
            "sim": {"speedup": 200, "luminaire": f"file:{flood}", "warmup_flux_rel": 0.0},
        },
        "test",
    )
    run = api.scan(cfg=cfg, sim=True, db=tmp_path / "runs.sqlite")
    result = run.result()
    assert result["status"] == "complete"
    assert abs(result["flux_lm"] - result["sim_truth_flux_lm"]) <= result["flux_u_lm"]
    out = tmp_path / "export_b.ies"
    info = run.export("ies", out, grid="5x2.5", system="B")
    assert info["system"] == "B" and info["system_flux_lm"] == pytest.approx(result["flux_lm"], rel=2e-3)
    back = summary(read_distribution(out))
    assert back["photometric_system"] == "B" and back["flux_lm"] == pytest.approx(result["flux_lm"], rel=2e-3)

"""A generated corpus of hostile inputs (issue 15): configs, SPECs, grids, photometric files, run ids,
output paths and unit conversions, each with the exit code it must get.

:func:`corpus` writes the files it needs into a folder and returns ``Case``s; the test runs each
through the real command line. Add a generator (or a value to a list) to grow it.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

GOOD_IES = """IES:LM-63-2019
[TEST] hostile corpus
[TESTLAB] goniorig
[ISSUEDATE] 2026-12-13
[MANUFAC] ACME
TILT=NONE
1 -1 1 4 1 1 2 0 0 0
1 1 10
0 30 60 90
0
1000 800 400 0
"""


@dataclass(frozen=True)
class Case:
    name: str
    args: tuple[str, ...]
    rc: int


#: float keys of the config, each with the section it lives in
FLOAT_KEYS = [
    ("arm", "distance_m"),
    ("arm", "min_distance_ratio"),
    ("axes.azimuth", "home_deg"),
    ("axes.azimuth", "velocity_rpm"),
    ("axes.azimuth", "acceleration_rpm2"),
    ("axes.azimuth", "tolerance_deg"),
    ("axes.azimuth", "dwell_s"),
    ("axes.azimuth", "timeout_s"),
    ("axes.azimuth", "gear_ratio"),
    ("axes.azimuth", "zero_offset_deg"),
    ("axes.elevation", "home_deg"),
    ("photometer", "settle_s"),
    ("photometer", "sample_interval_s"),
    ("photometer", "timeout_s"),
    ("scan", "reconnect_backoff_s"),
    ("scan.stabilisation", "spacing_s"),
    ("scan.stabilisation", "window_s"),
    ("scan.stabilisation", "max_spread_pct"),
    ("scan.stabilisation", "timeout_s"),
    ("sim", "speedup"),
    ("sim", "noise_rel"),
    ("sim", "noise_abs_lx"),
    ("sim", "ambient_lx"),
    ("sim", "warmup_tau_s"),
    ("sim", "power_w"),
    ("luminaire", "luminous_length_m"),
]
NONSENSE = ["nan", "inf", "-inf", "1e308", "-1e308", "1e-320"]  # 1e-320: a subnormal number

#: keys where only a positive number makes sense: -1 and 1e-320 are refused (issue 29)
POSITIVE_KEYS = [
    ("arm", "distance_m"),
    ("axes.azimuth", "velocity_rpm"),
    ("axes.azimuth", "acceleration_rpm2"),
    ("axes.azimuth", "tolerance_deg"),
    ("axes.azimuth", "timeout_s"),
    ("axes.azimuth", "gear_ratio"),
    ("axes.elevation", "velocity_rpm"),
    ("photometer", "timeout_s"),
    ("scan.stabilisation", "spacing_s"),
    ("scan.stabilisation", "window_s"),
    ("scan.stabilisation", "timeout_s"),
    ("sim", "speedup"),
    ("sim", "warmup_tau_s"),
    ("sim", "power_w"),
]
TINY = ["-1", "1e-320", "1e-30"]

BAD_CONFIGS = {
    "home-1000": "[axes.elevation]\nhome_deg = 1000\n",
    "home-minus-30": "[axes.azimuth]\nhome_deg = -30\n",
    "park-inf": "[scan]\npark_deg = [inf, 0]\n",
    "park-nan": "[scan]\npark_deg = [0, nan]\n",
    "park-outside": "[scan]\npark_deg = [0, 200]\n",
    "reference-outside": "[scan]\nreference_deg = [400, 0]\n",
    "distance-tiny": "[arm]\ndistance_m = 1e-300\n",
    "distance-zero": "[arm]\ndistance_m = 0\n",
    "distance-text": '[arm]\ndistance_m = "far"\n',
    "offset-behind": "[arm]\ncentre_offset_m = [0, 0, -5]\n",
    "offset-at-meter": "[arm]\ncentre_offset_m = [0, 0, -1]\n",
    "offset-nan": "[arm]\ncentre_offset_m = [nan, 0, 0]\n",
    "offset-huge": "[arm]\ncentre_offset_m = [1e300, 0, 0]\n",
    "offset-two": "[arm]\ncentre_offset_m = [0, 0]\n",
    "spot-flux-negative": '[sim]\nluminaire = "spot:flux=-1"\n',
    "spot-flux-inf": '[sim]\nluminaire = "spot:flux=inf"\n',
    "spot-s-negative": '[sim]\nluminaire = "spot:s=-2"\n',
    "unknown-luminaire": '[sim]\nluminaire = "laser:flux=1"\n',
    "limits-reversed": "[axes.elevation]\nlimits_deg = [90, 0]\n",
    "limits-beyond": "[axes.elevation]\nlimits_deg = [0, 270]\n",
    "ids-equal": "[axes.elevation]\nid = 1\n",
    "baud-odd": "[axes.azimuth]\nbaud = 1234\n[axes.elevation]\nbaud = 1234\n",
    "grid-bad": '[scan]\ngrid = "fifteen"\n',
    "grid-huge": '[scan]\ngrid = "0.01x0.01"\n',
    "grid-7": '[scan]\ngrid = "7x5"\n',
    "mode-bad": '[scan]\nmode = "zoom"\n',
    "coverage-bad": '[scan]\ncoverage = "moon"\n',
    "reference-every-negative": "[scan]\nreference_every = -1\n",
    "samples-zero": "[photometer]\nsamples = 0\n",
    "driver-unknown": '[photometer]\ndriver = "lightmeter9000"\n',
    "unknown-key": "[arm]\nradius_m = 1\n",
    "unknown-section": "[laser]\npower = 1\n",
    "spacing-too-wide": "[scan.stabilisation]\nspacing_s = 2000\nwindow_s = 1800\n",
    "faults-high": "[sim.faults]\nt10a = 0.9\n",
    "syntax-table": "[arm\ndistance_m = 1\n",
    "syntax-value": "[arm]\ndistance_m = \n",
    "syntax-duplicate": "[arm]\ndistance_m = 1\ndistance_m = 2\n",
    "syntax-string": '[run]\noperator = "unterminated\n',
    "section-a-value": "arm = 3\n",
    "seed-negative": "[sim]\nseed = -1\n",
    "seed-huge": "[sim]\nseed = 99999999999999999999\n",
    "gamma-range-subnormal": "[scan]\ngamma_range_deg = [0, 1e-320]\n",
    "gamma-range-below-a-step": "[scan]\ngamma_range_deg = [0, 1e-9]\n",
    "velocity-below-a-unit": "[axes.azimuth]\nvelocity_rpm = 0.05\n",
    "acceleration-below-a-unit": "[axes.elevation]\nacceleration_rpm2 = 100\n",
    "acceleration-zero": "[axes.elevation]\nacceleration_rpm2 = 0\n",
    "nested-arrays-900": "[run]\noperator = " + "[" * 900 + "]" * 900 + "\n",
    "nested-tables-300": "[run]\noperator = " + "{a = " * 300 + "1" + "}" * 300 + "\n",
    "dotted-key-20000": ".".join(["a"] * 20_000) + " = 1\n",
    "value-8mb": '[photometer]\ndriver = "' + "x" * 8_000_000 + '"\n',
    "list-for-number": "[arm]\ndistance_m = [1]\n",
    "bool-for-number": "[arm]\ndistance_m = true\n",
}

SPECS_BAD = [
    "spot:flux=inf",
    "spot:flux=nan",
    "spot:flux=-1",
    "spot:flux=0",
    "spot:flux=1e308",
    "spot:s=-2",
    "spot:s=nan",
    "spot:s=1e9",
    "spot:offset=nan/0/0",
    "spot:offset=1/2",
    "spot:offset=5/0/0",
    "spot:tilt=nan",
    "spot:tilt=400",
    "spot:tilt_azimuth=inf",
    "spot:cct=nan",
    "spot:cct=100",
    "spot:duv=1",
    "spot:flux",
    "spot:colour=red",
    "lambert:s=3",
    "disk:radius=-1",
    "disk:radius=inf",
    "laser:flux=1",
    "",
    "file:/nonexistent/x.ies",
    "file:FIFO",
    "file:ZERO",
    "file:PARTIAL",
    "spot:flux=10,flux=20",  # a key given twice: the last would silently win
    "spot:offset=0.999/0/0",  # the source at the meter's path (the arm is 1 m)
    "spot:offset=0/0/-0.5",
    "spot:s=8,S=9",
    "file:GOOD,bogus=1",  # an option a file SPEC does not take
    "file:GOOD,tilt=10,tilt=20",
]
SPECS_GOOD = [
    "spot:flux=1000,s=8",
    "lambert:flux=500",
    "iso:flux=1",
    "disk:flux=800,radius=0.05",
    "spot:tilt=180",
    "file:GOOD,tilt=10",
]

GRIDS_BAD = ["0x0", "-5x5", "0.01x0.01", "0.05x0.05", "abc", "7x5", "15x7", "1e308x5", "nanxnan", "15x5x5", "", "x"]
GRIDS_GOOD = ["15x5", "30x10", "90x45", "1x1"]


def _ies_mutants() -> dict[str, tuple[str, int]]:
    """name → (file text, expected rc of `rig integrate`)."""
    g = GOOD_IES
    swap = {
        "ok": (g, 0),
        "underscore-number": (g.replace("1000 800", "1_000 800"), 2),
        "nan-candela": (g.replace("1000 800", "nan 800"), 2),
        "inf-candela": (g.replace("1000 800", "inf 800"), 2),
        "hex-candela": (g.replace("1000 800", "0x10 800"), 2),
        "negative-candela": (g.replace("1000 800", "-1000 800"), 2),
        "denormal-candela": (g.replace("1000 800 400 0", "1e-310 0 0 0"), 2),
        "tiny-candela": (g.replace("1000 800 400 0", "1e-12 0 0 0"), 2),
        "multiplier-1e308": (g.replace("1 -1 1 4", "1 -1 1e308 4"), 2),
        "multiplier-zero": (g.replace("1 -1 1 4", "1 -1 0 4"), 2),
        "too-few-values": (g.replace("1000 800 400 0", "1000 800 400"), 2),
        "too-many-values": (g.replace("1000 800 400 0", "1000 800 400 0 5"), 2),
        "counts-huge": (g.replace("1 -1 1 4 1", "1 -1 1 99999999 1"), 2),
        "partial-0-18": (g.replace("0 30 60 90", "0 6 12 18"), 0),
        "partial-10-82": (g.replace("0 30 60 90", "10 34 58 82"), 0),
        "descending-angles": (g.replace("0 30 60 90", "0 60 30 90"), 2),
        "angle-200": (g.replace("0 30 60 90", "0 30 60 200"), 2),
        "negative-ballast": (g.replace("\n1 1 10\n", "\n-1 1 10\n"), 2),
        "zero-ballast": (g.replace("\n1 1 10\n", "\n0 1 10\n"), 2),
        "absurd-watts": (g.replace("\n1 1 10\n", "\n1 1 1e12\n"), 2),
        "negative-watts": (g.replace("\n1 1 10\n", "\n1 1 -10\n"), 2),
        "watts-1e-300": (g.replace("\n1 1 10\n", "\n1 1 1e-300\n"), 2),  # an efficacy of 1e303 lm/W
        "type-b": (g.replace("1 -1 1 4 1 1 2", "1 -1 1 4 1 2 2"), 0),  # a valid Type B file (issue 13)
        "type-b-h-200": (
            g.replace("1 -1 1 4 1 1 2", "1 -1 1 4 2 2 2").replace(
                "0\n1000 800 400 0\n", "0 200\n" + "1000 800 400 0\n" * 2
            ),
            2,
        ),
        "type-9": (g.replace("1 -1 1 4 1 1 2", "1 -1 1 4 1 9 2"), 2),
        "units-7": (g.replace("1 -1 1 4 1 1 2", "1 -1 1 4 1 1 7"), 2),
        "no-tilt": (g.replace("TILT=NONE\n", ""), 2),
        "truncated": (g[: g.index("0 30 60")], 2),
        "empty": ("", 2),
        "binary": (g + "\x00\x01\x02", 2),
        "version-bad": (g.replace("IES:LM-63-2019", "IES:LM-63-2099"), 2),
        "lamps-zero": (g.replace("1 -1 1 4", "0 -1 1 4"), 2),
        "horizontal-0-270": (
            g.replace("1 -1 1 4 1", "1 -1 1 4 28").replace(
                "0\n1000 800 400 0\n", " ".join(str(10 * k) for k in range(28)) + "\n" + "1000 800 400 0\n" * 28
            ),
            2,
        ),
        "arabic-indic-digits": (g.replace("1000 800", "\u0661\u0660\u0660\u0660 800"), 2),
        "fullwidth-digits": (g.replace("1000 800", "\uff11\uff10\uff10\uff10 800"), 2),
        "near-duplicate-vertical": (g.replace("0 30 60 90", "0 1e-12 60 90"), 2),
        "subnormal-vertical-steps": (g.replace("0 30 60 90", "0 1e-300 2e-300 3e-300"), 2),
        "luminous-size-1e308": (g.replace("1 -1 1 4 1 1 2 0 0 0", "1 -1 1 4 1 1 2 1e308 0 0"), 2),
        "luminous-size-minus-1e308": (g.replace("1 -1 1 4 1 1 2 0 0 0", "1 -1 1 4 1 1 2 0 -1e308 0"), 2),
        "all-zero": (g.replace("1000 800 400 0", "0 0 0 0"), 2),
        "horizontal-0-270-by-90": (
            g.replace("1 -1 1 4 1", "1 -1 1 4 4").replace(
                "0\n1000 800 400 0\n", "0 90 180 270\n" + "1000 800 400 0\n" * 4
            ),
            0,
        ),
    }
    return swap


def _ldt(conv: str = "1.0", flux: str = "1000", watts: str = "10", cd: str = "800 700 300 0") -> str:
    lines = [
        "ACME", "1", "1", "1", "0", "4", "30", "hostile", "lum", "LUM-1", "file.ldt", "2026-12-13",
        "100", "100", "50", "100", "100", "0", "0", "0", "0", "100", "100", conv, "0", "1",
        "-1", "LED", flux, "4000", "80", watts,
        *["1.0"] * 10, "0", "0", "30", "60", "90", *cd.split(),
    ]  # fmt: skip
    return "\n".join(lines) + "\n"


def _ldt_mutants() -> dict[str, tuple[str, int]]:
    return {
        "ldt-ok": (_ldt(), 0),
        "ldt-conversion-1e308": (_ldt(conv="1e308"), 2),
        "ldt-conversion-zero": (_ldt(conv="0"), 2),
        "ldt-flux-1e308": (_ldt(flux="1e308"), 2),
        "ldt-flux-negative": (_ldt(flux="-5"), 2),
        "ldt-watts-absurd": (_ldt(watts="1e15"), 2),
        "ldt-watts-1e-300": (_ldt(watts="1e-300"), 2),
        "ldt-denormal": (_ldt(cd="1e-320 0 0 0"), 2),
        "ldt-nan": (_ldt(cd="nan 1 1 1"), 2),
        "ldt-underscore": (_ldt(cd="8_00 700 300 0"), 2),
        "ldt-short": (_ldt()[:120], 2),
    }


def corpus(folder: Path, db: Path, run_id: str) -> list[Case]:  # noqa: C901 (the hostile-input corpus, one family of bad inputs after another)
    """Every hostile input, its files written into ``folder``; ``db`` holds the complete run ``run_id``."""
    folder.mkdir(parents=True, exist_ok=True)
    cases: list[Case] = []
    D = ("--db", str(db))

    def file(name: str, text: str | bytes) -> str:
        p = folder / name
        p.write_bytes(text if isinstance(text, bytes) else text.encode("utf-8", "surrogateescape"))
        return str(p)

    fifo = folder / "fifo.ies"
    os.mkfifo(fifo)
    zero = folder / "zero.ies"
    zero.symlink_to("/dev/zero")
    zero_toml = folder / "zero.toml"
    zero_toml.symlink_to("/dev/zero")
    fifo_toml = folder / "fifo.toml"
    os.mkfifo(fifo_toml)
    partial = file("partial.ies", GOOD_IES.replace("0 30 60 90", "0 6 12 18"))
    good = file("good.ies", GOOD_IES)

    # configs: every float key with every nonsense value, for `config check` and `scan --dry-run`
    for section, key in FLOAT_KEYS:
        for value in NONSENSE:
            p = file(f"cfg-{section}-{key}-{value}.toml", f"[{section}]\n{key} = {value}\n")
            cases.append(Case(f"config {section}.{key}={value}", ("config", "check", p), 2))
    for section, key in POSITIVE_KEYS:
        for value in TINY:
            p = file(f"cfg-{section}-{key}-tiny{value}.toml", f"[{section}]\n{key} = {value}\n")
            cases.append(Case(f"config {section}.{key}={value}", ("config", "check", p), 2))
    for name, text in BAD_CONFIGS.items():
        p = file(f"cfg-{name}.toml", text)
        cases.append(Case(f"config {name}", ("config", "check", p), 2))
        cases.append(Case(f"dry-run config {name}", ("scan", "--dry-run", "--config", p), 2))
    big = folder / "big.toml"
    with open(big, "wb") as f:
        f.truncate(17 * 1024 * 1024)
    specials = {
        "bom": (file("bom.toml", b"\xef\xbb\xbf[arm]\ndistance_m = 1.0\n"), 0),
        "latin1": (file("latin1.toml", b'[run]\noperator = "M\xfcller"\n'), 2),
        "binary": (file("binary.toml", bytes(range(256))), 2),
        "empty": (file("empty.toml", ""), 0),
        "comment-only": (file("comment.toml", "# nothing\n"), 0),
        "missing": (str(folder / "absent.toml"), 2),
        "directory": (str(folder), 2),
        "16-mib": (str(big), 2),
        "dev-zero": (str(zero_toml), 2),
        "fifo": (str(fifo_toml), 2),
    }
    for name, (p, rc) in specials.items():
        cases.append(Case(f"config file {name}", ("config", "check", p), rc))
    for example in sorted(Path(__file__).resolve().parents[1].glob("examples/*.toml")):
        cases.append(Case(f"example {example.name}", ("config", "check", str(example)), 0))

    # SPECs
    for spec in SPECS_BAD:
        spec = spec.replace("FIFO", str(fifo)).replace("ZERO", str(zero)).replace("PARTIAL", partial)
        spec = spec.replace("GOOD", good)
        cases.append(Case(f"spec {spec[:40]}", ("scan", "--sim", "--dry-run", "--luminaire", spec), 2))
        cases.append(Case(f"serve spec {spec[:40]}", ("sim", "serve", "--luminaire", spec), 2))
    for spec in SPECS_GOOD:
        spec = spec.replace("GOOD", good)
        cases.append(Case(f"spec {spec[:40]}", ("scan", "--sim", "--dry-run", "--luminaire", spec), 0))
    for height in ("inf", "nan", "0", "-3", "1e-320"):
        out = str(folder / "iso.png")
        cases.append(
            Case(f"isolux height {height}", ("plot", good, "--kind", "isolux", "--height", height, "--out", out), 2)
        )

    # grids
    for grid in GRIDS_BAD:
        cases.append(Case(f"grid {grid!r}", ("scan", "--dry-run", "--grid", grid), 2))
        cases.append(Case(f"export grid {grid!r}", ("export", run_id, "--format", "ies", "--grid", grid,
                                                    "--out", str(folder / "g.ies"), *D), 2))  # fmt: skip
    for grid in GRIDS_GOOD:
        cases.append(Case(f"grid {grid}", ("scan", "--dry-run", "--grid", grid), 0))
    # Type B/A steps: bounded before any work (0.01° grew to 23 GB; 1e-300 was a traceback)
    for step in ("0.01", "1e-300", "1e-320", "0.4", "0", "-2.5", "nan", "inf", "7"):
        args = ("export", run_id, "--format", "ies", "--system", "B", "--system-step", step)
        cases.append(Case(f"export system-step {step}", (*args, "--out", str(folder / "b.ies"), *D), 2))
    cases.append(Case("serve speedup inf", ("sim", "serve", "--speedup", "inf"), 2))

    # photometric files, through every command that reads one
    for name, (text, rc) in {**_ies_mutants(), **_ldt_mutants()}.items():
        p = file(f"{name}.{'ldt' if name.startswith('ldt') else 'ies'}", text)
        cases.append(Case(f"integrate {name}", ("integrate", p, "--json"), rc))
        plot_rc = rc if not name.startswith("partial") else 2  # cd/klm needs a total flux
        cases.append(
            Case(f"plot {name}", ("plot", p, "--kind", "polar", "--out", str(folder / f"{name}.png")), plot_rc)
        )
        if rc == 2:
            cases.append(Case(f"fit {name}", ("fit", p), 2))
            cases.append(Case(f"sim spec file:{name}", ("scan", "--sim", "--dry-run", "--luminaire", f"file:{p}"), 2))
    for name, p in {"fifo": fifo, "dev-zero": zero, "missing": folder / "nope.ies", "folder": folder}.items():
        for cmd in (("integrate", str(p)), ("plot", str(p), "--kind", "polar", "--out", str(folder / "f.png"))):
            cases.append(Case(f"{cmd[0]} {name}", cmd, 2))
    cases.append(Case("plot partial in cd", ("plot", partial, "--kind", "cartesian", "--units", "cd",
                                             "--out", str(folder / "partial-cd.png")), 0))  # fmt: skip

    # run ids
    ids = {
        "100k": "r" * 100_000,
        "empty": "",
        "traversal": "../../etc/passwd",
        "spaces": "r 2026",
        "unicode": "rünß-☃",
        "glob": "r*",
        "sql": "x' OR '1'='1",
        "newline": "r\nx",
    }
    for name, rid in ids.items():
        for cmd in (
            ("show", rid),
            ("integrate", rid),
            ("fit", rid),
            ("plot", rid, "--kind", "polar", "--out", str(folder / "id.png")),
            ("export", rid, "--format", "csv", "--out", str(folder / "id.csv")),
            ("report", rid, "--out", str(folder / "rep")),
            ("resume", rid),
        ):
            cases.append(Case(f"{cmd[0]} run id {name}", (*cmd, *D), 2))

    # output paths, checked before any work
    for suffix in (".csv", ".ies", ".png"):
        (folder / f"adir{suffix}").mkdir()
    outs = {
        "missing-folder": str(folder / "no" / "such" / "x"),
        "a-directory": str(folder / "adir"),
        "proc": "/proc/self/x",
        "dev": "/dev/x",
        "too-long": str(folder / ("n" * 300)),
    }
    for name, out in outs.items():
        cases.append(Case(f"export csv to {name}", ("export", run_id, "--format", "csv", "--out", out + ".csv", *D), 2))
        cases.append(Case(f"export ies to {name}", ("export", run_id, "--format", "ies", "--out", out + ".ies", *D), 2))
        cases.append(Case(f"plot to {name}", ("plot", run_id, "--kind", "polar", "--out", out + ".png", *D), 2))
    cases.append(Case("report to a file", ("report", run_id, "--out", file("afile.txt", "x"), *D), 2))
    cases.append(Case("report to /proc", ("report", run_id, "--out", "/proc/self/rep", *D), 2))
    cases.append(
        Case("scan --out to a file", ("scan", "--sim", "--grid", "90x45", "--out", file("f2.txt", "x"), *D), 2)
    )
    cases.append(Case("scan --out to /proc", ("scan", "--sim", "--grid", "90x45", "--out", "/proc/x", *D), 2))
    cases.append(
        Case("export wrong suffix", ("export", run_id, "--format", "ies", "--out", str(folder / "x.csv"), *D), 2)
    )
    cases.append(
        Case("export unknown format", ("export", run_id, "--format", "pdf", "--out", str(folder / "x.pdf"), *D), 2)
    )

    # unit conversions
    units = [
        (("1e308", "phot", "lux"), 2),
        (("-1e308", "phot", "lux"), 2),
        (("nan", "lux", "phot"), 2),
        (("inf", "lux", "phot"), 2),
        (("1", "cd/ft²", "nit"), 0),
        (("1", "cd/ft2", "nit"), 0),
        (("1", "lux", "nit"), 2),
        (("1", "parsec", "lux"), 2),
        (("one", "lux", "phot"), 2),
        (("1e-320", "lux", "phot"), 0),
    ]
    for args, rc in units:
        cases.append(Case(f"units {' '.join(args)}", ("units", *args), rc))
    return cases

"""What the distribution says of itself matches the repository (issue 27): the license, and one
import name.

The wheel installs the package ``goniorig`` only: ``rig/`` is mapped to ``goniorig``, ``drivers/``
and ``sim/`` to ``goniorig.drivers`` and ``goniorig.sim`` (pyproject's ``[tool.setuptools]``), so no
generic top-level name (``rig``, ``drivers``, ``sim``) collides with another package or a user's
own module.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MAPPED = {"rig": "goniorig", "drivers": "goniorig/drivers", "sim": "goniorig/sim"}


def test_the_license_file_is_the_one_the_metadata_names():
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert meta["license"] == {"text": "MIT"}
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("MIT License\n")
    assert "Permission is hereby granted, free of charge" in text


def test_the_package_list_names_every_folder_of_code():
    """The mapped package list is explicit; a new sub-folder of code left out of it would be
    missing from the wheel."""
    tool = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(tool["packages"])
    found = set()
    for folder, name in MAPPED.items():
        for init in (ROOT / folder).rglob("__init__.py"):
            rel = init.parent.relative_to(ROOT / folder)
            found.add(".".join([name.replace("/", "."), *rel.parts]))
    assert listed == found


@pytest.mark.wire
@pytest.mark.slow
def test_the_wheel_installs_goniorig_and_no_generic_top_level_name(tmp_path):
    """``pip wheel`` of the project (copied, so the build leaves the work tree alone): the wheel's
    top level is ``goniorig`` and its dist-info only, and every module of the three folders is in
    it at its mapped place, with the ``py.typed`` markers."""
    src = tmp_path / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md", "LICENSE"):
        shutil.copy(ROOT / name, src / name)
    for folder in MAPPED:
        shutil.copytree(ROOT / folder, src / folder, ignore=shutil.ignore_patterns("__pycache__"))
    out = tmp_path / "wheel"
    r = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(out), str(src)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    (wheel,) = out.glob("goniorig-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    top = {n.split("/", 1)[0] for n in names}
    assert top == {"goniorig", next(t for t in top if t.endswith(".dist-info"))}
    for folder, place in MAPPED.items():
        for f in (ROOT / folder).rglob("*"):
            if f.suffix in (".py", ".typed") and "__pycache__" not in f.parts:
                assert f"{place}/{f.relative_to(ROOT / folder).as_posix()}" in names
    entry = zipfile.ZipFile(wheel).read(next(n for n in names if n.endswith("entry_points.txt"))).decode()
    assert "rig = goniorig.cli:main" in entry


def test_no_module_shadows_a_name_of_the_api():
    """``import goniorig.X`` sets the package's attribute X to the module, which would hide the
    API's lazy name X (``goniorig.convert(...)`` calling a module): no module may share a name of
    ``goniorig.__all__``."""
    import goniorig

    modules = {p.stem for p in (ROOT / "rig").glob("*.py")} | {p.name for p in (ROOT / "rig").iterdir() if p.is_dir()}
    assert not modules & set(goniorig.__all__)

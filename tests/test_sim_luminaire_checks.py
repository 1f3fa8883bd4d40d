"""The simulated luminaire against the rig it stands in (issue 29): a source whose photometric
centre is offset to half the arm's distance or more is refused, as a configured centre offset is;
a disk as large as the distance is warned about as near field, as a real luminaire with its
dimensions entered would be."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from goniorig.cli import app


@pytest.mark.parametrize("spec", ["spot:offset=0.999/0/0", "spot:offset=0/0.3/-0.45"])
def test_a_simulated_source_at_the_meters_path_is_refused(spec):
    r = CliRunner().invoke(app, ["scan", "--sim", "--dry-run", "--luminaire", spec])
    assert r.exit_code == 2 and "must be below half the distance" in r.stderr


def test_a_one_metre_disk_at_one_metre_is_near_field(tmp_path):
    db = tmp_path / "runs.sqlite"
    args = ["scan", "--sim", "--grid", "90x30", "--db", str(db), "--json", "--luminaire"]
    big = json.loads(CliRunner().invoke(app, [*args, "disk:flux=800,radius=0.5"]).stdout)
    small = json.loads(CliRunner().invoke(app, [*args, "disk:flux=800,radius=0.05"]).stdout)
    near = next(w for w in big["warnings"] if w["code"] == "near_field")
    assert "1 m is 1 × the largest luminous dimension 1 m" in near["message"]
    assert not any(w["code"] == "near_field" for w in small["warnings"])  # 0.1 m at 1 m: 10 ×

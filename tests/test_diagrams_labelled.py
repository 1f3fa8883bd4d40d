"""Diagrams a designer can read (issue 27): titled with the luminaire (the run id in small print),
the polar halves labelled so a tilted beam's direction shows, a cone diagram checked against the
analytic cosⁿ spot, PDF from ``rig plot``, and figures returned to a notebook when no path is given."""

from __future__ import annotations

import math

import numpy as np
import pytest
from analytic import spot
from typer.testing import CliRunner

from goniorig import api
from goniorig.cli import app
from goniorig.outputs import diagrams
from goniorig.photometry.distribution import Distribution, Symmetry

runner = CliRunner()


def _tilted_toward_c0(tilt_deg: float = 20.0) -> Distribution:
    c, g = np.arange(0, 360, 15.0), np.arange(0, 90.1, 2.5)
    cc, gg = np.meshgrid(np.radians(c), np.radians(g), indexing="ij")
    axis = np.array([math.sin(math.radians(tilt_deg)), 0.0, -math.cos(math.radians(tilt_deg))])  # toward C0
    d = np.stack([np.sin(gg) * np.cos(cc), np.sin(gg) * np.sin(cc), -np.cos(gg)], axis=-1)
    return Distribution(c, g, 1000.0 * np.clip(d @ axis, 0.0, None) ** 8, Symmetry.NONE)


def test_the_polar_diagram_draws_c0_on_the_right_and_says_so():
    info = diagrams.polar(_tilted_toward_c0(), None, title="ACME DL-100", subtitle="run r1")
    fig = info["figure"]
    try:
        assert info["halves"] == {"right": ["C0", "C90"], "left": ["C180", "C270"]}
        ax = fig.axes[0]
        solid = next(line for line in ax.get_lines() if line.get_label() == "C0–C180")
        theta, r = solid.get_data()
        # the beam leans toward C0: its peak is drawn at +20° (counter-clockwise from the bottom: right)
        assert math.degrees(theta[int(np.argmax(r))]) == pytest.approx(20.0, abs=0.5)
        x, _ = ax.transData.transform((theta[int(np.argmax(r))], float(np.max(r))))
        centre_x, _ = ax.transData.transform((0.0, 0.0))
        assert x > centre_x
        texts = [t.get_text() for t in ax.texts] + [t.get_text() for t in fig.texts]
        assert "C0 (solid), C90 (dashed)" in texts and "C180 (solid), C270 (dashed)" in texts
        assert fig._suptitle.get_text() == "ACME DL-100" and "run r1" in texts
    finally:
        import matplotlib.pyplot as plt

        plt.close(fig)


@pytest.mark.parametrize("s", [4, 20])
def test_the_cone_diagram_is_the_analytic_spots(s):
    # I = I0 cos^s γ: E on the axis I0/h²; half beam angle acos(0.5^(1/s)); ⌀ = 2 h tan(half)
    dist = spot(s, Symmetry.AXIAL, step=0.5)
    info = diagrams.cone(dist, None)
    import matplotlib.pyplot as plt

    plt.close(info["figure"])
    half = math.acos(0.5 ** (1 / s))
    for h, e, d in zip(info["heights_m"], info["centre_lx"], info["diameter_m"]["C0-C180"], strict=True):
        assert e == pytest.approx(1000.0 / h**2, rel=1e-6)
        assert d == pytest.approx(2 * h * math.tan(half), rel=2e-3)
    assert info["heights_m"] == [1.0, 2.0, 3.0, 4.0, 5.0]


def test_a_lambertian_without_a_beam_edge_has_no_cone(tmp_path):
    flat = Distribution(np.array([0.0]), np.arange(0, 90.1, 5.0), np.full((1, 19), 100.0), Symmetry.AXIAL)
    with pytest.raises(Exception, match="no cone diagram"):
        diagrams.cone(flat, tmp_path / "c.png")
    assert not (tmp_path / "c.png").exists()


def test_plot_writes_pdf_and_the_run_is_titled_by_its_luminaire(sim_run, tmp_path):
    _, db, run_id, _ = sim_run
    out = tmp_path / "polar.pdf"
    r = runner.invoke(app, ["plot", run_id, "--kind", "polar", "-o", str(out), "--db", str(db)])
    assert r.exit_code == 0, r.output
    assert out.read_bytes().startswith(b"%PDF-")
    run = api.open_run(run_id, db)
    assert run.title() == "ACME Lighting DL-100" and run.subtitle() == f"run {run_id}"
    fig = run.plot("cone")  # no path: the figure, for a notebook
    try:
        assert fig.__class__.__name__ == "Figure"
        texts = [t.get_text() for t in fig.texts]
        assert fig._suptitle.get_text() == "ACME Lighting DL-100" and f"run {run_id}" in texts
    finally:
        import matplotlib.pyplot as plt

        plt.close(fig)
    r = runner.invoke(app, ["plot", run_id, "--kind", "polar", "-o", str(tmp_path / "p.jpg"), "--db", str(db)])
    assert r.exit_code == 2 and "use .png, .svg or .pdf" in r.stderr


@pytest.mark.parametrize("kind", ["polar", "cartesian", "isocandela", "isolux", "cone"])
def test_the_small_print_sits_between_the_title_and_the_plot(kind):
    """The run id under the title overlaps neither the title nor any axes' frame (as drawn: the
    text boxes from the renderer)."""
    draw = getattr(diagrams, kind)
    info = draw(spot(8.0, Symmetry.AXIAL, step=2.5), None, title="ACME DL-100", subtitle="run r20261222-080808-4f38")
    fig = info["figure"]
    try:
        fig.canvas.draw()
        r = fig.canvas.get_renderer()
        texts = [t for t in [*fig.texts, *(t for ax in fig.axes for t in ax.texts)] if t.get_text().startswith("run ")]
        (small,) = texts
        box = small.get_window_extent(r)
        titles = [fig._suptitle] if fig._suptitle is not None else []
        titles += [ax.title for ax in fig.axes if ax.title.get_text() == "ACME DL-100"]
        (title,) = titles
        assert not box.overlaps(title.get_window_extent(r)) and box.y1 <= title.get_window_extent(r).y0 + 1
        for ax in fig.axes:
            assert box.y0 >= ax.get_window_extent(r).y1 - 1, (kind, box, ax.get_window_extent(r))
    finally:
        import matplotlib.pyplot as plt

        plt.close(fig)

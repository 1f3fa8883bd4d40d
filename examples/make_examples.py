"""Regenerate the shipped example files: a 1200 lm, 15 W downlight (cos⁸ with a slight C0/C180 asymmetry).

Run: python examples/make_examples.py
"""

from pathlib import Path

import numpy as np

from goniorig.outputs.formats import write_ies, write_ldt
from goniorig.photometry.distribution import Distribution, Symmetry

HERE = Path(__file__).parent


def downlight() -> Distribution:
    s, flux = 8.0, 1200.0
    i0 = flux * (s + 1) / (2 * np.pi)
    c = np.arange(0.0, 180.1, 15.0)
    g = np.arange(0.0, 180.1, 5.0)
    gr, cr = np.radians(g)[None, :], np.radians(c)[:, None]
    cd = i0 * np.cos(np.minimum(gr, np.pi / 2)) ** s * (1 + 0.25 * np.sin(gr) ** 2 * np.cos(cr))
    cd = np.where(g[None, :] >= 90, 0.0, cd)
    kw = {
        "TEST": "EXAMPLE-001",
        "TESTLAB": "goniorig example (synthetic data)",
        "ISSUEDATE": "2026-12-12",
        "MANUFAC": "goniorig",
        "LUMCAT": "DL-1200",
        "LUMINAIRE": "Synthetic downlight, cos^8 with 25 % C0/C180 asymmetry",
        "LAMP": "LED module",
    }
    return Distribution(c, g, cd, Symmetry.BILATERAL, input_watts=15.0, keywords=kw)


if __name__ == "__main__":
    d = downlight()
    write_ies(d, HERE / "downlight.ies")
    write_ldt(d, HERE / "downlight.ldt")

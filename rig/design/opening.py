"""The luminous opening of a luminaire, as its files and the run's config state it, and its projected
area seen from a direction (the area a glare calculation divides the intensity by).

Axes: the length runs along the C0–C180 plane, the width along C90–C270 (IES LM-63; EULUMDAT lines
16 and 17), the height is vertical. A round opening has a diameter instead of length × width.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from goniorig.photometry.distribution import Distribution

_FEET_M = 0.3048


@dataclass(frozen=True)
class Opening:
    """A luminous opening (m): rectangular length × width × height, or round (diameter × height)."""

    length_m: float
    width_m: float
    height_m: float = 0.0
    round: bool = False

    @property
    def bottom_area_m2(self) -> float:
        """Area of the downward-facing face (m²): π d²/4 or length × width."""
        if self.round:
            return math.pi * self.length_m**2 / 4.0
        return self.length_m * self.width_m

    def projected_area_m2(self, c_deg, gamma_deg):
        """Area (m²) seen from direction (C, γ), γ < 90° below the luminaire:
        A_p = A_bottom·cos γ + A_side(C)·sin γ, with A_side = d·h (round) or
        w·h·|cos C| + l·h·|sin C| (the faces normal to C0 and to C90)."""
        c, g = np.radians(np.asarray(c_deg, dtype=float)), np.radians(np.asarray(gamma_deg, dtype=float))
        if self.round:
            side = self.length_m * self.height_m
        else:
            side = self.height_m * (self.width_m * np.abs(np.cos(c)) + self.length_m * np.abs(np.sin(c)))
        return self.bottom_area_m2 * np.cos(g) + side * np.sin(g)


def opening_of(dist: Distribution) -> Opening | None:
    """The opening a file states (IES width/length/height in its units, negative for round; EULUMDAT
    lines 16–21 in mm), or None when it gives no luminous area."""
    ex = dist.extra if isinstance(dist.extra, dict) else {}
    if ex.get("format") == "ldt" and isinstance(ex.get("header"), dict):
        h = ex["header"]
        length, width = float(h.get(16, 0.0)) / 1000.0, float(h.get(17, 0.0)) / 1000.0
        height = float(np.mean([float(h.get(k, 0.0)) for k in (18, 19, 20, 21)])) / 1000.0
        op = Opening(length, length, height, round=True) if width == 0 else Opening(length, width, height)
    elif "width" in ex and "length" in ex:
        scale = _FEET_M if int(ex.get("units", 2)) == 1 else 1.0
        w, ln, h = (float(ex.get(k, 0.0)) * scale for k in ("width", "length", "height"))
        op = Opening(abs(w), abs(w), abs(h), round=True) if w < 0 else Opening(ln, w, h)
    else:
        return None
    return op if op.bottom_area_m2 > 0 else None


def opening_from_config(lum) -> Opening | None:
    """The opening of a run's ``[luminaire]`` section (a :class:`goniorig.config.LuminaireConfig`,
    or a mapping of its keys; m), or None when no luminous area was entered."""

    def value(key: str) -> float:
        return float(lum.get(key, 0.0) if isinstance(lum, dict) else getattr(lum, key))

    dia, height = value("luminous_diameter_m"), value("luminous_height_m")
    if dia > 0:
        return Opening(dia, dia, height, round=True)
    op = Opening(value("luminous_length_m"), value("luminous_width_m"), height)
    return op if op.bottom_area_m2 > 0 else None

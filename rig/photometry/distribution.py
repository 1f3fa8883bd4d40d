"""The in-memory luminous intensity distribution every format reads into and writes from.

Coordinates are Type C (C-γ): γ = 0° is nadir (the luminaire's optical axis for a downlight),
γ = 180° zenith; C runs counter-clockwise from the C0 reference direction. Intensities are
absolute candela (file multipliers and cd/klm scalings already applied).

Only the planes a symmetry needs are stored:

=============== ====================== =================================
symmetry        stored C planes        rule for the others
=============== ====================== =================================
``none``        0 ≤ C < 360 (or ≤ 360) —
``axial``       one plane (C = 0)      I(C, γ) = I(0, γ)
``bilateral``   0 … 180                I(C) = I(360 − C)  (about C0–C180)
``bilateral90`` 90 … 270               I(C) = I(180 − C)  (about C90–C270)
``quadrant``    0 … 90                 both planes above
=============== ====================== =================================
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from functools import cached_property

import numpy as np


class Symmetry(StrEnum):
    """Horizontal (C) symmetry of a distribution; see the module table."""

    NONE = "none"
    AXIAL = "axial"
    BILATERAL = "bilateral"
    BILATERAL90 = "bilateral90"
    QUADRANT = "quadrant"


_C_RANGE = {
    Symmetry.AXIAL: (0.0, 0.0),
    Symmetry.QUADRANT: (0.0, 90.0),
    Symmetry.BILATERAL: (0.0, 180.0),
    Symmetry.BILATERAL90: (90.0, 270.0),
}


@dataclass(frozen=True)
class Distribution:
    """Luminous intensity I(C, γ) in cd on a C-γ grid.

    Attributes:
        c_deg: stored C angles, ascending (deg).
        gamma_deg: γ angles, ascending, within [0, 180] (deg).
        cd: intensities, shape (len(c_deg), len(gamma_deg)), absolute candela.
        symmetry: which C planes are implied by the stored ones.
        lamp_lumens: total rated lamp flux (lm) for relative photometry; None for absolute.
        input_watts: luminaire input power (W), None when unknown.
        keywords: descriptive metadata (IES keywords, or LDT text fields mapped to them).
        extra: format-specific header values kept for writing the file back.
    """

    c_deg: np.ndarray
    gamma_deg: np.ndarray
    cd: np.ndarray
    symmetry: Symmetry
    lamp_lumens: float | None = None
    input_watts: float | None = None
    keywords: dict[str, str] = field(default_factory=dict)
    extra: dict[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        c = np.asarray(self.c_deg, dtype=float).reshape(-1)
        g = np.asarray(self.gamma_deg, dtype=float).reshape(-1)
        v = np.asarray(self.cd, dtype=float)
        object.__setattr__(self, "c_deg", c)
        object.__setattr__(self, "gamma_deg", g)
        object.__setattr__(self, "cd", v)
        object.__setattr__(self, "symmetry", Symmetry(self.symmetry))
        if v.shape != (c.size, g.size):
            raise ValueError(f"cd has shape {v.shape}, expected {(c.size, g.size)}")
        if g.size < 2 or np.any(np.diff(g) <= 0) or g[0] < 0 or g[-1] > 180:
            raise ValueError("gamma angles must be ≥ 2, strictly ascending and within [0, 180]")
        if np.any(np.diff(c) <= 0):
            raise ValueError("C angles must be strictly ascending")
        if not np.all(np.isfinite(v)) or np.any(v < 0):
            raise ValueError("intensities must be finite and non-negative")
        lo_hi = _C_RANGE.get(self.symmetry)
        if lo_hi is not None and (abs(c[0] - lo_hi[0]) > 1e-9 or abs(c[-1] - lo_hi[1]) > 1e-9):
            raise ValueError(f"{self.symmetry} symmetry needs C planes from {lo_hi[0]:g} to {lo_hi[1]:g}")
        if self.symmetry is Symmetry.NONE and (c[0] < 0 or c[-1] > 360):
            raise ValueError("C angles must lie within [0, 360]")

    @property
    def absolute(self) -> bool:
        """True for absolute photometry (no rated lamp flux)."""
        return self.lamp_lumens is None

    @cached_property
    def gamma_profiles(self):
        """The γ interpolants of every plane of :meth:`expanded` (:class:`rig.interp.ProfileSet`:
        each plane's :class:`rig.interp.Piecewise`, "linear" mode, even at the poles), evaluated
        together and built once: a distribution is immutable, and evaluating it at many directions
        (exports, designer tables) would otherwise build every plane's spline per call."""
        from goniorig.photometry.interp import ProfileSet, pole_ends  # deferred: would load scipy

        _, cd = self.expanded()
        return ProfileSet(self.gamma_deg, cd, even_ends=pole_ends(self.gamma_deg))

    @cached_property
    def c_basis(self):
        """The periodic cubic spline over C (radians from the first plane) of the identity: its value
        at C is the weight of each plane of :meth:`expanded` in the interpolant there (a spline is
        linear in its data), built once; None with fewer than three planes."""
        from scipy.interpolate import CubicSpline  # deferred: would load scipy

        c, _ = self.expanded()
        if c.size < 3:
            return None
        eye = np.eye(c.size)
        knots = np.radians(np.append(c, c[0] + 360.0))
        return CubicSpline(knots, np.concatenate([eye, eye[:1]], axis=0), bc_type="periodic", axis=0)

    def expanded(self) -> tuple[np.ndarray, np.ndarray]:
        """All C planes on the full circle implied by the symmetry.

        Returns (c_deg, cd) with unique C in [0, 360), ascending; a 360° plane duplicating
        0° is merged into it (averaged, in case a writer gave them different values).
        """
        c, v = self.c_deg, self.cd
        sym = self.symmetry
        if sym is Symmetry.AXIAL:
            return np.array([0.0]), v.copy()
        if sym is Symmetry.QUADRANT:
            c, v = _mirror(c, v, 180.0)  # → 0..180
            c, v = _mirror(c, v, 360.0)  # → 0..360
        elif sym is Symmetry.BILATERAL:
            c, v = _mirror(c, v, 360.0)
        elif sym is Symmetry.BILATERAL90:
            # I(C) = I(180 − C): planes 90..270 give 270..450 ≡ -90..90
            mc = (180.0 - c) % 360.0
            c, v = np.concatenate([c, mc]), np.concatenate([v, v])
        c = np.asarray(c, dtype=float) % 360.0
        order = np.argsort(c, kind="stable")
        c, v = c[order], v[order]
        keep_c, keep_v = [], []
        for ci, vi in zip(c, v, strict=True):
            if keep_c and abs(ci - keep_c[-1]) < 1e-9:
                keep_v[-1] = 0.5 * (keep_v[-1] + vi)
            else:
                keep_c.append(ci)
                keep_v.append(vi)
        # a 360 plane became 0: if the last one is ~360 (wrapped), merge with the first
        if len(keep_c) > 1 and abs(keep_c[-1] - 360.0) < 1e-9:
            keep_v[0] = 0.5 * (keep_v[0] + keep_v.pop())
            keep_c.pop()
        return np.array(keep_c), np.array(keep_v)

    def total_lamp_lumens(self) -> float | None:
        """Rated lamp flux (lm) for relative photometry; None for absolute photometry."""
        return self.lamp_lumens


def _mirror(c: np.ndarray, v: np.ndarray, about_twice: float) -> tuple[np.ndarray, np.ndarray]:
    """Append the mirror images C' = about_twice − C of the planes (excluding the mirror plane itself)."""
    mc = about_twice - c
    fresh = np.array([not np.any(np.abs(c - m) < 1e-9) for m in mc])
    return np.concatenate([c, mc[fresh]]), np.concatenate([v, v[fresh]])

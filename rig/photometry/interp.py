"""Kink-aware piecewise-cubic interpolation of sampled intensity profiles, and its exact integrals.

Real distributions have kinks: a downlight's intensity reaches zero at γ = 90° and stays there, a
cut-off shield drops it to zero part-way. A cubic laid across such a point rings and loses the
accuracy it has elsewhere, so the samples are split into segments at every zero sample that borders
a non-zero one, and each segment gets its own cubic spline.

Two modes:

- ``linear``: a cubic spline through the values.
- ``log``: a cubic spline through log(values), exponentiated; exact for Gaussian-like beams and far
  better for narrow spots (cosˢ with large s). It needs positive values, so a segment's zero end
  points are joined to it by straight lines.
- ``lines``: straight lines between the samples (the industry's linear interpolation), a
  second-order reading of the data that the flux's uncertainty weighs against the cubics.

Where a profile is even about an end point (the poles γ = 0° and 180° of a C-integrated profile),
that end gets a zero-slope (clamped) condition.

Integrals of f(x)·w(x) over any [lo, hi] are computed piece by piece with 16-point Gauss–Legendre
quadrature on each knot interval, which for a cubic (or exp of a cubic) times sin x over intervals
of up to 90° is exact to rounding.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

MODES = ("linear", "log", "lines")

_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)
_ZERO_REL = 1e-12


@dataclass(frozen=True)
class _Piece:
    """One segment [lo, hi] and its evaluator."""

    lo: float
    hi: float
    knots: np.ndarray
    f: Callable[[np.ndarray], np.ndarray]


def zero_breaks(y: np.ndarray) -> list[int]:
    """Indices where the profile must be split: the ends, and every zero sample next to a non-zero one."""
    y = np.asarray(y, dtype=float)
    n = y.size
    scale = float(np.max(np.abs(y))) if n else 0.0
    zero = np.abs(y) <= _ZERO_REL * scale
    breaks = {0, n - 1}
    for j in range(1, n - 1):
        if zero[j] and (not zero[j - 1] or not zero[j + 1]):
            breaks.add(j)
    return sorted(breaks)


def _spline(x: np.ndarray, y: np.ndarray, even_lo: bool, even_hi: bool) -> Callable[[np.ndarray], np.ndarray]:
    """The cubic spline through (x, every column of y), three samples or more (two are a line,
    :func:`_batched`): zero slope at an even end, else not-a-knot (natural with three samples)."""
    flat = np.zeros(y.shape[1:])  # zero slope, of every column
    left = (1, flat) if even_lo else "not-a-knot"
    right = (1, flat) if even_hi else "not-a-knot"
    if x.size == 3 and left == right == "not-a-knot":
        left = right = "natural"
    from scipy.interpolate import CubicSpline  # (here: importing scipy costs a second at every start)

    return CubicSpline(x, y, bc_type=(left, right))


def pole_ends(gamma_deg) -> tuple[bool, bool]:
    """Whether a γ grid's first and last samples are the poles (0°, 180°), about which a profile is even."""
    return abs(gamma_deg[0]) < 1e-9, abs(gamma_deg[-1] - 180.0) < 1e-9


def gamma_profile(gamma_deg, values, mode: str = "linear") -> Piecewise:
    """The γ interpolant of one plane's values: even about a pole (0° or 180°) the grid reaches."""
    return Piecewise(gamma_deg, values, mode=mode, even_ends=pole_ends(gamma_deg))


class Piecewise:
    """A kink-aware interpolant of samples (x ascending, degrees), evaluated and integrated in radians.

    ``even_ends`` says whether the profile is even about its first / last sample (zero slope there).
    """

    def __init__(self, x_deg, y, mode: str = "linear", even_ends: tuple[bool, bool] = (False, False)):
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}")
        x = np.radians(np.asarray(x_deg, dtype=float))
        y = np.asarray(y, dtype=float)
        if x.size != y.size or x.size < 2 or np.any(np.diff(x) <= 0):
            raise ValueError("need ≥ 2 samples with strictly ascending x")
        self.mode = mode
        self.x = x
        self.y = y
        scale = float(np.max(np.abs(y)))
        self._zero = np.abs(y) <= _ZERO_REL * scale
        self.pieces: list[_Piece] = []
        for spec in _pieces(y, mode, even_ends):  # the segments, as ProfileSet makes them for many planes
            lo, hi, f = _batched(x, y[None, :], spec)
            self.pieces.append(_Piece(lo, hi, x[spec[1] : spec[2] + 1], lambda t, f=f: f(t)[0]))

    @property
    def log_ok(self) -> bool:
        """True if every non-zero segment is positive, so the log mode is available."""
        return bool(np.all(self.y[~self._zero] > 0))

    def __call__(self, x_deg) -> np.ndarray:
        """Interpolated values at x (degrees); 0 outside the sampled range."""
        t = np.radians(np.asarray(x_deg, dtype=float))
        out = np.zeros_like(t)
        for p in self.pieces:
            m = (t >= p.lo) & (t <= p.hi)
            if np.any(m):
                out[m] = p.f(t[m])
        return out

    def integral(self, lo_deg: float, hi_deg: float, weight: Callable[[np.ndarray], np.ndarray] | None = None) -> float:
        """∫ f(x)·w(x) dx over [lo, hi] ∩ sampled range, x in radians (w = 1 when not given)."""
        lo, hi = np.radians(lo_deg), np.radians(hi_deg)
        total = 0.0
        for p in self.pieces:
            edges = np.clip(p.knots, lo, hi)
            a, b = edges[:-1], edges[1:]
            keep = b > a
            if not np.any(keep):
                continue
            a, b = a[keep], b[keep]
            mid, half = 0.5 * (a + b), 0.5 * (b - a)
            t = mid[:, None] + half[:, None] * _GL_X[None, :]
            v = p.f(t.ravel()).reshape(t.shape)
            if weight is not None:
                v = v * weight(t)
            total += float(np.sum(half[:, None] * _GL_W[None, :] * v))
        return total


class ProfileSet:
    """The γ interpolants of many planes sampled on one γ grid (the rows of ``values``, planes × γ),
    evaluated together: each plane's is :class:`Piecewise`'s (same segments, modes and end
    conditions, from the same :func:`_pieces` and :func:`_batched`; a Piecewise is a set of one
    plane), but the planes whose segments coincide (the same kinks, so the same pieces) share one
    spline through their stacked values, built and evaluated once. A distribution of 144 planes then
    costs one spline instead of 144, and one evaluation per piece instead of one per plane."""

    def __init__(self, x_deg, values, mode: str = "linear", even_ends: tuple[bool, bool] = (False, False)):
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}")
        x = np.radians(np.asarray(x_deg, dtype=float))
        y = np.atleast_2d(np.asarray(values, dtype=float))
        if x.size != y.shape[1] or x.size < 2 or np.any(np.diff(x) <= 0):
            raise ValueError("need ≥ 2 samples with strictly ascending x")
        self.x, self.planes = x, y.shape[0]
        groups: dict[tuple, list[int]] = {}
        for j, row in enumerate(y):
            groups.setdefault(tuple(_pieces(row, mode, even_ends)), []).append(j)
        #: per group: the planes, and its pieces (lo, hi, evaluator of every plane's values at t)
        self._groups = [(np.array(rows), [_batched(x, y[rows], spec) for spec in key]) for key, rows in groups.items()]

    def __call__(self, x_deg) -> np.ndarray:
        """Every plane's interpolated values at x (degrees): planes × x; 0 outside the sampled range."""
        t = np.radians(np.asarray(x_deg, dtype=float)).ravel()
        out = np.zeros((self.planes, t.size))
        for rows, pieces in self._groups:
            part = np.zeros((rows.size, t.size))
            for lo, hi, f in pieces:  # in Piecewise's order: a later piece wins at a shared end
                m = (t >= lo) & (t <= hi)
                if np.any(m):
                    part[:, m] = f(t[m])
            out[rows] = part
        return out


def _pieces(y: np.ndarray, mode: str, even_ends: tuple[bool, bool]) -> list[tuple]:
    """A plane's pieces as :class:`Piecewise` makes them, by kind and sample range: ("zero" | "line"
    | "spline" | "log", first, last, even at the first, even at the last)."""
    scale = float(np.max(np.abs(y)))
    zero = np.abs(y) <= _ZERO_REL * scale
    brk = zero_breaks(y)
    last = y.size - 1
    out: list[tuple] = []
    for a, b in zip(brk[:-1], brk[1:], strict=True):
        lo_even, hi_even = even_ends[0] and a == 0, even_ends[1] and b == last
        z = zero[a : b + 1]
        if np.all(z):
            out.append(("zero", a, b, False, False))
        elif mode == "lines":
            out.append(("line", a, b, False, False))
        elif mode == "linear" or np.any(y[a : b + 1][~z] <= 0):
            out.append(("spline", a, b, lo_even, hi_even))
        else:  # log mode: zero end points peeled off as straight lines
            i0, i1 = a, b
            if z[0]:
                out.append(("line", a, a + 1, False, False))
                i0, lo_even = a + 1, False
            if z[-1]:
                i1, hi_even = b - 1, False
            if i1 > i0:
                out.append(("log", i0, i1, lo_even, hi_even))
            if z[-1]:
                out.append(("line", b - 1, b, False, False))
    return out


def _batched(x: np.ndarray, y: np.ndarray, spec: tuple) -> tuple[float, float, Callable[[np.ndarray], np.ndarray]]:
    """One piece of every plane of a group (rows of ``y``): (lo, hi, t ↦ planes × t)."""
    kind, a, b, even_lo, even_hi = spec
    xs, ys = x[a : b + 1], y[:, a : b + 1]
    if kind == "zero":
        return xs[0], xs[-1], lambda t: np.zeros((ys.shape[0], t.size))
    if kind == "line" or xs.size == 2:
        vals = np.log(ys) if kind == "log" else ys
        f = _lines(xs, vals)
        return xs[0], xs[-1], (lambda t: np.exp(f(t))) if kind == "log" else f
    spl = _spline(xs, (np.log(ys) if kind == "log" else ys).T, even_lo, even_hi)
    if kind == "log":
        return xs[0], xs[-1], lambda t: np.exp(spl(t)).T
    return xs[0], xs[-1], lambda t: spl(t).T


def _lines(x: np.ndarray, y: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    """Straight lines between the samples of every row of ``y`` (np.interp's, row by row)."""
    return lambda t: np.array([np.interp(t, x, row) for row in y])

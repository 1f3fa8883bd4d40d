"""Emission models whose total flux is exactly known (docs/reference.md, Conventions).

Frames: the world has z up, so nadir is −z. A direction (unit vector) has γ = angle from nadir and
C = atan2(y, x), counter-clockwise seen from above, with C0 along +x. Each model is defined in its
own frame, whose optical axis (γ = 0) points along −z; ``tilt_deg`` turns that axis away from nadir
towards azimuth ``tilt_azimuth_deg``. ``offset_m`` moves the photometric centre away from the rig's
centre of rotation (the world uses it for distances and angles of incidence).

=================== ======================================== ===========================
model               I(γ) in cd                                total flux Φ (lm)
=================== ======================================== ===========================
Isotropic           Φ / 4π                                    Φ
Lambertian          (Φ/π) cos γ, γ < 90°                      Φ
WarnSpot            Φ (s+1)/(2π) cosˢ γ, γ < 90°              Φ
Disk (radius r)     far field (Φ/π) cos γ; near field exact   Φ = π L · π r²
Tabulated           bilinear in (C, γ), periodic in C         its exact integral
=================== ======================================== ===========================
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from goniorig.geometry import angles, direction  # noqa: F401  (one geometry for rig and sim)

_GL_X, _GL_W = np.polynomial.legendre.leggauss(8)


def cct_to_uv_prime(cct_k: float, duv: float = 0.0) -> tuple[float, float]:
    """CIE 1976 (u′, v′) of a correlated colour temperature and Δuv (Ohno 2013, CIE 1960 uv; v′ = 1.5 v)."""
    import colour  # deferred: would load colour

    u, v = colour.CCT_to_uv(np.array([cct_k, duv]), method="Ohno 2013")
    return float(u), float(1.5 * v)


def _tilt_matrix(tilt_deg: float, azimuth_deg: float) -> np.ndarray:
    """Rotation taking the model's axis (−z) to the tilted axis, about the horizontal axis ⟂ to azimuth."""
    t, a = math.radians(tilt_deg), math.radians(azimuth_deg)
    axis = np.array([math.sin(a), -math.cos(a), 0.0])  # turns −z towards (cos a, sin a, 0)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(t) * k + (1 - math.cos(t)) * (k @ k)


@dataclass
class Luminaire:
    """Base: a luminous intensity distribution with a known total flux, a tilt and a centre offset."""

    flux_lm: float
    tilt_deg: float = 0.0
    tilt_azimuth_deg: float = 0.0
    offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    #: colour: T_cp (K) and Δuv on the axis, and T_cp at γ = 90° (a phosphor LED is bluer on axis)
    cct_k: float = 4000.0
    cct_edge_k: float | None = None
    duv: float = 0.0
    _rot: np.ndarray = field(init=False, repr=False)
    _uv_ends: tuple | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        if not self.flux_lm > 0:
            raise ValueError("flux must be positive")
        self._rot = _tilt_matrix(self.tilt_deg, self.tilt_azimuth_deg)

    @property
    def centre(self) -> np.ndarray:
        """Photometric centre in the world frame (m)."""
        return np.asarray(self.offset_m, dtype=float)

    def local_gamma_c(self, dirs) -> tuple[np.ndarray, np.ndarray]:
        """(C, γ) in the model's own frame of world directions (…, 3)."""
        local = np.asarray(dirs, dtype=float) @ self._rot  # R⁻¹ d = Rᵀ d
        return angles(local)

    def intensity(self, dirs) -> np.ndarray:
        """I (cd) towards world directions (…, 3)."""
        c, g = self.local_gamma_c(dirs)
        return self._intensity_local(c, g)

    def chromaticity(self, dirs) -> np.ndarray:
        """CIE 1976 (u′, v′) of the light towards world directions (…, 3) → (…, 2).

        u′v′ moves on a straight line from the axis colour (T_cp = ``cct_k``) to the edge colour
        (``cct_edge_k``, both at Δuv = ``duv``) with weight w = min(1, 1 − cos γ): w = 0 on the axis,
        1 at γ = 90° and beyond. The ends come from the Planckian locus (Ohno 2013, colour-science).
        """
        if self._uv_ends is None:
            self._uv_ends = tuple(cct_to_uv_prime(t, self.duv) for t in (self.cct_k, self.cct_edge_k or self.cct_k))
        _, g = self.local_gamma_c(dirs)
        w = np.clip(1.0 - np.cos(np.radians(g)), 0.0, 1.0)[..., None]
        a, b = (np.asarray(e) for e in self._uv_ends)
        return a + w * (b - a)

    def intensity_cg(self, c_deg, gamma_deg) -> np.ndarray:
        """I (cd) towards world C-γ angles."""
        return self.intensity(direction(c_deg, gamma_deg))

    def illuminance(self, point, normal) -> np.ndarray:
        """E (lx) on a small receiver at ``point`` (m) with unit ``normal``: I·cos θᵢ / d² (far field).

        Light arriving from behind the receiver gives 0.
        """
        p = np.asarray(point, dtype=float)
        n = np.asarray(normal, dtype=float)
        v = p - self.centre
        d = np.linalg.norm(v, axis=-1)
        u = v / d[..., None]
        cos_i = np.clip(-np.sum(u * n, axis=-1), 0.0, None)
        return self.intensity(u) * cos_i / d**2

    def _intensity_local(self, c_deg, gamma_deg) -> np.ndarray:
        raise NotImplementedError

    def _gamma_breaks(self) -> np.ndarray:
        """γ (deg) where the local intensity may have a kink: quadrature panels end there."""
        return np.array([0.0, 90.0, 180.0])

    def _c_breaks(self) -> np.ndarray:
        return np.array([0.0])

    def integrated_flux(self, per_panel: int | None = None, n_c: int = 720) -> float:
        """Φ = ∫ I dΩ (lm) by quadrature of the model's own intensity over the sphere, in its own frame.

        This is the physics' answer, independent of the parameters' stated flux: Gauss–Legendre in γ
        on panels between the model's kinks (against sin γ), and in C the periodic trapezoid on n_c
        planes, refined so that every C break is a node (exact for the piecewise-linear C of a table).
        """
        gb = np.unique(np.clip(self._gamma_breaks(), 0.0, 180.0))
        x, w = np.polynomial.legendre.leggauss(per_panel or (48 if gb.size <= 4 else 6))
        g_nodes, g_weights = [], []
        for a, b in zip(np.radians(gb[:-1]), np.radians(gb[1:]), strict=True):
            if b <= a:
                continue
            g_nodes.append(0.5 * (a + b) + 0.5 * (b - a) * x)
            g_weights.append(0.5 * (b - a) * w)
        g = np.concatenate(g_nodes)
        wg = np.concatenate(g_weights) * np.sin(g)
        c = np.union1d(np.linspace(0.0, 360.0, n_c, endpoint=False), np.mod(self._c_breaks(), 360.0))
        widths = np.diff(np.append(c, c[0] + 360.0))
        wc = np.radians(0.5 * (widths + np.roll(widths, 1)))
        cc, gg = np.meshgrid(c, np.degrees(g), indexing="ij")
        i = self._intensity_local(cc, gg)
        return float(wc @ i @ wg)


@dataclass
class Isotropic(Luminaire):
    """I = Φ/4π in every direction."""

    def _intensity_local(self, c_deg, gamma_deg):
        return np.full(np.shape(gamma_deg), self.flux_lm / (4 * math.pi))


@dataclass
class WarnSpot(Luminaire):
    """Warn spotlight I(γ) = Φ (s+1)/(2π) cosˢ γ for γ < 90°, 0 beyond (s = 1 is Lambertian)."""

    s: float = 1.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.s > 0:
            raise ValueError("s must be positive")

    @property
    def i0(self) -> float:
        """On-axis intensity Φ (s+1)/(2π), cd."""
        return self.flux_lm * (self.s + 1) / (2 * math.pi)

    def _intensity_local(self, c_deg, gamma_deg):
        cg = np.cos(np.radians(np.asarray(gamma_deg, dtype=float)))
        return np.where(cg > 0, self.i0 * np.clip(cg, 0.0, None) ** self.s, 0.0)


@dataclass
class Lambertian(WarnSpot):
    """I(γ) = (Φ/π) cos γ for γ < 90°."""

    s: float = 1.0

    def __post_init__(self) -> None:
        self.s = 1.0
        super().__post_init__()


@dataclass
class Disk(Lambertian):
    """A uniform Lambertian disk of ``radius_m`` facing its axis; radiance L = Φ / (π² r²).

    Far away it is a Lambertian point source. Near it, :meth:`illuminance` integrates the disk exactly
    (E = ∫ L cos θ_s cos θ_r / ρ² dA, Gauss–Legendre in r and φ), which on the axis equals
    π L r² / (r² + R²) (docs/reference.md, Conventions): the point approximation errs by −r²/(r² + R²).
    """

    radius_m: float = 0.05

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.radius_m > 0:
            raise ValueError("radius must be positive")

    @property
    def radiance(self) -> float:
        """L (cd/m²)."""
        return self.flux_lm / (math.pi**2 * self.radius_m**2)

    def illuminance(self, point, normal):
        p = np.atleast_2d(np.asarray(point, dtype=float))
        n = np.atleast_2d(np.asarray(normal, dtype=float))
        n = np.broadcast_to(n, p.shape)
        axis = self._rot @ np.array([0.0, 0.0, -1.0])
        e1 = np.cross(axis, [1.0, 0.0, 0.0] if abs(axis[0]) < 0.9 else [0.0, 1.0, 0.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(axis, e1)
        # radial Gauss–Legendre (ρ dρ) and a uniform grid in φ (exact for periodic integrands)
        nr, nphi = 24, 48
        xr, wr = np.polynomial.legendre.leggauss(nr)
        r = 0.5 * self.radius_m * (xr + 1)
        wr = 0.5 * self.radius_m * wr * r
        phi = np.linspace(0, 2 * math.pi, nphi, endpoint=False)
        w = np.repeat(wr * (2 * math.pi / nphi), nphi)
        pts = self.centre + (r[:, None, None] * (np.cos(phi)[None, :, None] * e1 + np.sin(phi)[None, :, None] * e2))
        pts = pts.reshape(-1, 3)
        v = p[:, None, :] - pts[None, :, :]
        d2 = np.sum(v * v, axis=-1)
        d = np.sqrt(d2)
        cos_s = np.clip(np.sum(v * axis, axis=-1) / d, 0.0, None)
        cos_r = np.clip(-np.sum(v * n[:, None, :], axis=-1) / d, 0.0, None)
        e = self.radiance * np.sum(w * cos_s * cos_r / d2, axis=-1)
        return e.reshape(np.shape(point)[:-1]) if np.ndim(point) > 1 else e[0]


@dataclass
class Tabulated(Luminaire):
    """A distribution from (C, γ, I) arrays on the full circle: bilinear in (C, γ), periodic in C.

    ``c_deg`` must be unique in [0, 360), ``gamma_deg`` ascending within [0, 180], ``cd`` shaped
    (len(c), len(γ)). ``flux_lm`` is computed: the exact integral of the bilinear interpolant
    (trapezoid in C, which is exact for a function linear in C, and Gauss–Legendre in γ).
    """

    flux_lm: float = 0.0
    c_deg: np.ndarray = field(default_factory=lambda: np.array([0.0]))
    gamma_deg: np.ndarray = field(default_factory=lambda: np.array([0.0, 180.0]))
    cd: np.ndarray = field(default_factory=lambda: np.ones((1, 2)))

    def __post_init__(self) -> None:
        self.c_deg = np.asarray(self.c_deg, dtype=float)
        self.gamma_deg = np.asarray(self.gamma_deg, dtype=float)
        self.cd = np.asarray(self.cd, dtype=float)
        if self.cd.shape != (self.c_deg.size, self.gamma_deg.size):
            raise ValueError("cd must be shaped (len(c), len(gamma))")
        self.flux_lm = self._exact_flux()
        super().__post_init__()

    def _exact_flux(self) -> float:
        g = np.radians(self.gamma_deg)
        a, b = g[:-1], g[1:]
        mid, half = 0.5 * (a + b), 0.5 * (b - a)
        t = mid[:, None] + half[:, None] * _GL_X[None, :]
        frac = (t - a[:, None]) / (b - a)[:, None]
        # ∫ I sin γ dγ per plane, I linear in γ on each cell
        lo, hi = self.cd[:, :-1, None], self.cd[:, 1:, None]
        per_plane = np.sum(half[None, :, None] * _GL_W * (lo + (hi - lo) * frac) * np.sin(t), axis=(1, 2))
        if self.c_deg.size == 1:
            return float(2 * math.pi * per_plane[0])
        cc = np.append(self.c_deg, self.c_deg[0] + 360.0)
        widths = np.radians(np.diff(cc))
        w = 0.5 * (widths + np.roll(widths, 1))
        return float(w @ per_plane)

    def _gamma_breaks(self) -> np.ndarray:
        return np.union1d([0.0, 180.0], self.gamma_deg)

    def _c_breaks(self) -> np.ndarray:
        return self.c_deg

    def _along_gamma(self, plane: np.ndarray, g: np.ndarray) -> np.ndarray:
        """I (cd) of the planes ``plane`` (indices into ``cd``) at γ ``g`` (deg), one per point.

        Linear in γ between the tabulated angles, ``cd[:, 0]`` below the first and 0 beyond the
        last: the same numbers as ``np.interp(g, gamma_deg, row, left=row[0], right=0)`` row by
        row (its formula, slope·(γ − γⱼ) + Iⱼ), for only the planes each point needs.
        """
        gd, cd = self.gamma_deg, self.cd  # (two γ at least: one alone has no flux, refused at construction)
        j = np.clip(np.searchsorted(gd, g, side="right") - 1, 0, gd.size - 2)
        lo, hi = cd[plane, j], cd[plane, j + 1]
        out = (hi - lo) / (gd[j + 1] - gd[j]) * (g - gd[j]) + lo
        out = np.where(g == gd[-1], cd[plane, -1], out)
        out = np.where(g < gd[0], cd[plane, 0], out)
        return np.where(g > gd[-1], 0.0, out)

    def _intensity_local(self, c_deg, gamma_deg):
        c = np.asarray(c_deg, dtype=float) % 360.0
        g = np.asarray(gamma_deg, dtype=float)
        gr = g.ravel()
        if self.c_deg.size == 1:
            return self._along_gamma(np.zeros(gr.size, dtype=int), gr).reshape(g.shape)
        cc = np.append(self.c_deg, self.c_deg[0] + 360.0)
        cf = np.where(c.ravel() < self.c_deg[0], c.ravel() + 360.0, c.ravel())
        k = np.clip(np.searchsorted(cc, cf, side="right") - 1, 0, cc.size - 2)
        frac = (cf - cc[k]) / (cc[k + 1] - cc[k])
        below = self._along_gamma(k, gr)
        above = self._along_gamma((k + 1) % self.c_deg.size, gr)
        return (below * (1 - frac) + above * frac).reshape(g.shape)

"""The near field of a luminous opening: what readings at a finite distance make of a uniform
Lambertian disk, the model by which the ``near_field`` warning states its expected biases.

A uniform Lambertian disk of radius r and radiance L, read by a meter at distance d from its centre
and at angle γ from its axis, the meter facing the centre, receives

    E(γ, d) = L ∫ cos θ_s cos θ_r / ρ² dA

(θ_s from the disk's normal, θ_r from the meter's, ρ the distance from the element dA). The rig
turns a reading into an intensity as I = E d², where far away I = π r² L cos γ. On the axis,
E = π L r² / (r² + d²) exactly, so the intensity reads low by r² / (r² + d²). Off the axis, the
near-field reading falls off more slowly than cos γ, so the beam angle (IES: the angle between the
directions of half the maximum intensity) reads wider than the far field's 120°.

The integral is taken on a polar grid of the disk: the midpoint rule in r (weights r dr) and a
uniform grid in φ (exact for a periodic integrand).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

#: the far-field beam angle of a Lambertian source: 2 arccos ½ (deg)
FAR_FIELD_BEAM_DEG = 120.0


def relative_intensity(gamma_deg, d_over_r: float, n_r: int = 96, n_phi: int = 192) -> np.ndarray:
    """E(γ, d)·d² / (π r² L): the intensity the rig reads at distance d (in radii) and angle γ (deg)
    from a uniform Lambertian disk, over the far field's intensity on its axis (1 at γ = 0, d → ∞)."""
    g = np.radians(np.atleast_1d(np.asarray(gamma_deg, dtype=float)))
    d = float(d_over_r)
    r = (np.arange(n_r) + 0.5) / n_r  # radii of unit disk, midpoints
    phi = 2 * math.pi * np.arange(n_phi) / n_phi
    w = np.repeat(r / n_r * (2 * math.pi / n_phi), n_phi)  # r dr dφ
    qx = np.repeat(r, n_phi) * np.tile(np.cos(phi), n_r)
    qy = np.repeat(r, n_phi) * np.tile(np.sin(phi), n_r)
    px, pz = d * np.sin(g)[:, None], d * np.cos(g)[:, None]  # the meter, in the plane y = 0
    vx, vy, vz = px - qx[None, :], -qy[None, :], pz
    rho2 = vx * vx + vy * vy + vz * vz
    rho = np.sqrt(rho2)
    cos_s = np.clip(vz / rho, 0.0, None)
    cos_r = np.clip((vx * px + vz * pz) / (d * rho), 0.0, None)  # the meter faces the centre
    e = np.sum(w * cos_s * cos_r / rho2, axis=1)  # E / L
    return e * d * d / math.pi


def beam_angle_deg(d_over_r: float) -> float:
    """The IES beam angle (deg) the rig reads from a uniform Lambertian disk at d (in radii): twice
    the γ where the read intensity falls to half of its value on the axis (120° far away)."""
    half = 0.5 * float(relative_intensity(0.0, d_over_r)[0])
    return 2.0 * brentq(lambda g: float(relative_intensity(g, d_over_r)[0]) - half, 0.0, 90.0, xtol=1e-6)


def axis_bias(d_over_r: float) -> float:
    """The relative error of the intensity read on the axis, −r² / (r² + d²) (exact)."""
    return -1.0 / (1.0 + float(d_over_r) ** 2)

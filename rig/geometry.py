"""Directions in the rig's frame: Type C angles (C, γ) ↔ unit vectors.

The frame has z up, so nadir (γ = 0) is −z and the zenith (γ = 180°) +z; C = atan2(y, x) runs
counter-clockwise seen from above, with C0 along +x (docs/reference.md, Conventions):

    û(C, γ) = (sin γ cos C, sin γ sin C, −cos γ).

The meter on the arm at (C, γ) sits at d · û and faces the rig centre (its normal is −û).
"""

from __future__ import annotations

import numpy as np


def direction(c_deg, gamma_deg) -> np.ndarray:
    """Unit vectors (…, 3) for C-γ angles in degrees."""
    c, g = np.radians(np.asarray(c_deg, dtype=float)), np.radians(np.asarray(gamma_deg, dtype=float))
    c, g = np.broadcast_arrays(c, g)
    return np.stack([np.sin(g) * np.cos(c), np.sin(g) * np.sin(c), -np.cos(g)], axis=-1)


def angles(vectors) -> tuple[np.ndarray, np.ndarray]:
    """(C, γ) in degrees of direction vectors (…, 3); C in [0, 360)."""
    v = np.asarray(vectors, dtype=float)
    v = v / np.linalg.norm(v, axis=-1, keepdims=True)
    gamma = np.degrees(np.arccos(np.clip(-v[..., 2], -1.0, 1.0)))
    c = np.degrees(np.arctan2(v[..., 1], v[..., 0])) % 360.0
    return c, gamma

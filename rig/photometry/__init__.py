"""Photometry on a distribution: the C-γ grid and its interpolants, the flux and zones, beam
angles (quantities), the photometric systems A, B and C, and the near-field checks."""

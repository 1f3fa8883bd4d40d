"""The tables lighting designers use, from a distribution: coefficients of utilisation, the
spacing criterion, UGR, the BUG rating, the luminous opening, and the figures `rig integrate` states."""

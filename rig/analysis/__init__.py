"""From readings to results: the reduction of a run (drift, zero level, intensities, the
flux and its budget), the blur correction, the emcee fits and their models, PSIS-LOO, colour, checks."""

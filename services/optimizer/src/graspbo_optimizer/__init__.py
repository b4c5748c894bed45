"""graspbo's optimiser: Gaussian process, expected improvement, DIRECT, ask/tell."""

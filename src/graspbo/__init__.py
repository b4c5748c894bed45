"""graspbo: robot grasps found by Bayesian optimisation over a distributed trial service."""

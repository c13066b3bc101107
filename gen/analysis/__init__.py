"""Analyses of the closed loop, run on a generated library: stability, the paper, contact, safety,
the MuJoCo model."""

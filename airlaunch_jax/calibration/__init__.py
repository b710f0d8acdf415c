"""Calibration: observed drops in (`experiments`), the posterior of the model's unknowns out (`fit`)."""

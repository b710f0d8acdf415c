"""The carrier's wake as data: the CFD case and dataset, and the fitted field."""

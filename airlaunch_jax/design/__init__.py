"""Design optimisation: the loss, the optimiser and its compiled programs."""

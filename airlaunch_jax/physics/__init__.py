"""Physical models: each a pure function of the scenario and of positions/velocities."""

"""Time integration: state, equations of motion, RK4 scan, trajectory and metrics."""

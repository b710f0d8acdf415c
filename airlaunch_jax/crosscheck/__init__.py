"""Independent checks: MJCF export, MuJoCo MJX as a second engine, the tip-off in MuJoCo's C engine, and the tolerances each is held to."""

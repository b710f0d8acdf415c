"""`python -m airlaunch_jax`: the `airlaunch` command."""
from .cli import main

raise SystemExit(main())

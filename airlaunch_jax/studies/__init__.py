"""Studies: the source paper's three, and nominal against robust design."""

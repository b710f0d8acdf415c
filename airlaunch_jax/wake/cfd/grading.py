"""Geometric cell grading for blockMesh: expansion ratios from a wanted first cell."""


def expansion_for_first_cell(length, n, first):
    """Expansion ratio (last / first cell) of n geometric cells over `length` starting at `first`."""
    if n < 2:
        return 1.0
    if first * n >= length:            # cells grow shorter: solve for q < 1
        lo, hi = 1e-6, 1.0
    else:
        lo, hi = 1.0, 10.0
    for _ in range(200):
        q = 0.5 * (lo + hi)
        total = first * n if abs(q - 1.0) < 1e-12 else first * (q**n - 1.0) / (q - 1.0)
        if total > length:
            hi = q
        else:
            lo = q
    return q ** (n - 1)


def section(length_fraction, n, length, first=None, last=None):
    """One multi-grading section `(length fraction, cells, expansion)` with a fixed end cell."""
    seg = length_fraction * length
    if first is not None:
        r = expansion_for_first_cell(seg, n, first)
    elif last is not None:
        r = 1.0 / expansion_for_first_cell(seg, n, last)
    else:
        r = 1.0
    return (length_fraction, n, r)


def grading_text(sections):
    return "(" + " ".join(f"({f:.8g} {n} {r:.8g})" for f, n, r in sections) + ")"

"""Compiled programs kept across calls: one bounded cache, keyed on structure and options.

Every program the package builds for reuse (the Monte Carlo block, the failure drivers'
gradient, the optimiser's value-and-gradient, MJX's batched rollout) lives in a
`ProgramCache`. The rule for its key: everything that changes the traced program and is not
an argument of it. That is the structure of the inputs (a dispersion structure, the paths
of the design variables, a block size), the `Options` it was built with, the float
precision, and any value baked into the program as a constant (`value_key`). Values passed
as arguments (seed, numbers, base scenario where it is an argument) stay out of the key, so
another run with other values reuses the program. The cache is bounded: past its size the
least recently used program is dropped.
"""
import collections
import hashlib

import jax
import numpy as np


class ProgramCache:
    """A least-recently-used map from a hashable key to a built program."""

    def __init__(self, name, size=8):
        if size < 1:
            raise ValueError(f"ProgramCache size = {size}: allowed 1 or more")
        self.name, self.size = name, size
        self._programs = collections.OrderedDict()

    def get(self, key, build):
        """The program for `key`, built by `build()` the first time it is asked for."""
        try:
            program = self._programs[key]
        except KeyError:
            program = self._programs[key] = build()
            while len(self._programs) > self.size:
                self._programs.popitem(last=False)
        else:
            self._programs.move_to_end(key)
        return program

    def __contains__(self, key):
        return key in self._programs

    def __len__(self):
        return len(self._programs)

    def clear(self):
        self._programs.clear()


def _leaf_key(leaf):
    if isinstance(leaf, (bool, int, float, complex, str, type(None))):
        return leaf
    a = np.asarray(leaf)
    return (a.shape, a.dtype.str, hashlib.sha1(np.ascontiguousarray(a).tobytes()).hexdigest())


def value_key(tree):
    """A hashable key of a PyTree's structure and values, for a tree baked into a program as a
    constant: two trees have the same key exactly when their structure (static fields
    included) and every leaf's shape, dtype and bytes are the same. Arrays are hashed by
    content, so a scenario holding a fitted wake's tables has a key (a plain `hash` of it
    raises TypeError)."""
    leaves, treedef = jax.tree_util.tree_flatten(tree)
    return (treedef, tuple(_leaf_key(x) for x in leaves))

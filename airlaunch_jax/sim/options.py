"""Program options: how the simulator's programs are compiled, never what they compute.

An `Options` is frozen and hashable. It is passed explicitly where a program is built
(`simulate`, `monte_carlo`, `failure_drivers`, `optimise`), as MuJoCo MJX passes its model's
`opt`, and it is part of every compiled program's cache key and of a stored Monte Carlo run's
manifest: a resume under other options is refused by name. Every form computes the same
flight; they differ in the program XLA compiles, so the last bits of a metric can differ
between forms (the tests hold each form to the default).
"""
import dataclasses
from dataclasses import dataclass

import jax

STAGES = ("auto", "loop", "unrolled")
CONTACT_BRANCHES = ("groups", "step", "none")
VECTOR_FORMS = ("stack", "sum")


class OptionsError(ValueError):
    """An option outside its allowed values; the message names the option, its value and them."""


@dataclass(frozen=True)
class Options:
    """How a program is compiled.

    stages: the four RK4 stages as one traced evaluation in a `fori_loop` ("loop": the
        smallest program, the fastest compile), written in line ("unrolled": the compiler may
        fuse across them; a CPU batch steps about 1.4x faster for 1.5x the compile time), or
        "auto": unrolled in the forward Monte Carlo block on an accelerator (1e6 samples in
        15.85 s against 17.92 s with the loop on one H100, benchmarks/RESULTS.md), the loop
        everywhere else (the CPU, single flights, differentiated programs, whose unrolled
        stages compile slowly).
    contact_branches: how a step skips the contact it cannot need: "groups" (one `lax.cond`
        a step, inside it one per contact group and stage), "step" (the step's branch alone)
        or "none" (no branch: all contact work at every step). The skipped parts are exactly
        zero, so the flights are the same; a GPU's runtime reads each branch's predicate back
        to the host, which is what "none" avoids.
    vector_form: how the equations of motion assemble small vectors: "stack" (a concatenation
        in XLA) or "sum" (components times one-hot constants, added: elementwise work a GPU
        kernel can fuse across). On the CPU "sum" is 1.25x slower; on a GPU it is untimed.
    step_unroll: steps written in line per iteration of the step loop (`lax.scan(unroll=)`).
    """
    stages: str = "auto"
    contact_branches: str = "groups"
    vector_form: str = "stack"
    step_unroll: int = 1

    def __post_init__(self):
        for name, allowed in (("stages", STAGES), ("contact_branches", CONTACT_BRANCHES),
                              ("vector_form", VECTOR_FORMS)):
            value = getattr(self, name)
            if value not in allowed:
                raise OptionsError(f"Options.{name} = {value!r}: allowed {', '.join(map(repr, allowed))}")
        if isinstance(self.step_unroll, bool) or not isinstance(self.step_unroll, int) or self.step_unroll < 1:
            raise OptionsError(f"Options.step_unroll = {self.step_unroll!r}: allowed an integer of 1 or more")

    def unrolled(self, batched_forward=False, backend=None):
        """True where the RK4 stages are written in line. `batched_forward`: the program is the
        forward Monte Carlo block; `backend`: the platform it compiles for (None: JAX's
        default backend, asked only when "auto" needs it)."""
        if self.stages != "auto":
            return self.stages == "unrolled"
        if not batched_forward:
            return False
        return (backend or jax.default_backend()) != "cpu"

    def resolved(self, batched_forward=False, backend=None):
        """The same options with "auto" replaced by the stage form it compiles to: what a
        stored run records, so that a resume on another backend is compared by what ran."""
        stages = "unrolled" if self.unrolled(batched_forward, backend) else "loop"
        return dataclasses.replace(self, stages=stages)

    def as_dict(self):
        return dataclasses.asdict(self)


DEFAULT = Options()


def options_or_default(options):
    """`options`, or the default where None; anything else is refused by name."""
    if options is None:
        return DEFAULT
    if not isinstance(options, Options):
        raise OptionsError(f"options = {options!r}: allowed an airlaunch_jax.Options or None")
    return options

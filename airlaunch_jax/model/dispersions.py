"""Dispersions: the scatter of a scenario's inputs, one distribution per float field.

A `Dispersions` maps scenario paths (`"vehicle.mass_kg"`, `"chute.drag_area_m2"`) to a
`Normal`, `TruncatedNormal`, `Uniform` or `Fixed` distribution. Sample i of a run with seed
s draws field f from `fold_in(fold_in(key(s), i), crc32(f))`: it depends on (s, i, f) only,
so it is the same whatever the chunk size, the number of devices or the other fields
dispersed.

Checks happen before anything is traced, each naming the key: an unknown field, a static
or switched-off one, a malformed entry, and a spread that lets a sample leave the field's
physical range (the range in `airlaunch_jax.model.scenario`). A normal distribution reaches its
mean +- 6 std in about one sample in 5e8; one whose 6-std span leaves the range is refused,
with a truncated normal suggested. Each field's extreme values are also run through
`validate`, so a spread that would break the time step's stability bound is refused too.

The file format (`load_dispersions`) is TOML, one table per field under its part:

    [chute.drag_area_m2]
    dist = "uniform"        # normal | truncated_normal | uniform | fixed
    lo = 2.0
    hi = 4.0
    source = "paper section 3.3: CA 2-4 m^2"
"""
import dataclasses
import difflib
import math
import zlib
from dataclasses import dataclass
from importlib import resources

import jax
import jax.numpy as jnp

from .scenario import Scenario
from .validation import ScenarioError, validate
from ..io.toml_file import read_toml

NORMAL_REACH_STD = 6.0   # a normal's support for the range check: mean +- 6 std


class DispersionError(ScenarioError):
    """A dispersion that is malformed, names an unknown field or leaves a physical range."""


# ---------------------------------------------------------------- distributions

class _Drawn:
    """A distribution draws from its numbers (`numbers()`, host floats) with `draw`, a static
    method that takes them as constants or as traced arguments alike (`sample_numbers`);
    `centre(numbers)` is its location (mean, or the middle of a uniform) and
    `shifted(numbers, d)` the numbers of the same distribution moved by d (bounds included),
    both traceable: how a flight-to-flight scatter is centred on an epistemic draw."""

    def sample(self, key, dtype):
        return self.draw(self.numbers(), key, dtype)

    def location(self):
        """The distribution's centre (host float)."""
        return float(self.centre(self.numbers()))

    def moved(self, d):
        """The same distribution moved by d (host floats): its bounds move too."""
        if isinstance(self, TruncatedNormal):
            return TruncatedNormal(self.mean + d, self.std, self.lo + d, self.hi + d)
        return type(self)(*self.shifted(self.numbers(), d))


@dataclass(frozen=True)
class Normal(_Drawn):
    mean: float
    std: float

    def numbers(self):
        return (self.mean, self.std)

    @staticmethod
    def draw(numbers, key, dtype):
        mean, std = numbers
        return mean + std * jax.random.normal(key, (), dtype)

    @staticmethod
    def centre(numbers):
        return numbers[0]

    @staticmethod
    def shifted(numbers, d):
        return (numbers[0] + d, numbers[1])

    def support(self):
        return self.mean - NORMAL_REACH_STD * self.std, self.mean + NORMAL_REACH_STD * self.std

    def spread(self):
        return self.std

    def _check(self, where):
        _finite(where, mean=self.mean, std=self.std)
        if not self.std > 0.0:
            raise DispersionError(f"{where}: std = {self.std!r} must be > 0 (use Fixed for no spread)")


@dataclass(frozen=True)
class TruncatedNormal(_Drawn):
    mean: float
    std: float
    lo: float
    hi: float

    def numbers(self):
        # the standardised bounds in Python's float64, whether drawn with constants or arguments
        return (self.mean, self.std, (self.lo - self.mean) / self.std, (self.hi - self.mean) / self.std)

    @staticmethod
    def draw(numbers, key, dtype):
        mean, std, a, b = numbers
        return mean + std * jax.random.truncated_normal(key, a, b, (), dtype)

    @staticmethod
    def centre(numbers):
        return numbers[0]

    @staticmethod
    def shifted(numbers, d):
        # the standardised bounds move with the mean: the bounds shift by d too
        return (numbers[0] + d,) + tuple(numbers[1:])

    def support(self):
        return self.lo, self.hi

    def spread(self):
        # standard deviation of the truncated normal (Johnson, Kotz and Balakrishnan, ch. 13)
        a, b = (self.lo - self.mean) / self.std, (self.hi - self.mean) / self.std
        pdf = lambda x: math.exp(-0.5 * x * x) / math.sqrt(2.0 * math.pi)
        cdf = lambda x: 0.5 * (1.0 + math.erf(x / math.sqrt(2.0)))
        z = cdf(b) - cdf(a)
        m1 = (pdf(a) - pdf(b)) / z
        var = 1.0 + (a * pdf(a) - b * pdf(b)) / z - m1 * m1
        return self.std * math.sqrt(max(var, 0.0))

    def _check(self, where):
        _finite(where, mean=self.mean, std=self.std, lo=self.lo, hi=self.hi)
        if not self.std > 0.0:
            raise DispersionError(f"{where}: std = {self.std!r} must be > 0 (use Fixed for no spread)")
        if not self.lo < self.hi:
            raise DispersionError(f"{where}: lo = {self.lo!r} must be below hi = {self.hi!r}")
        if (self.hi - self.mean) / self.std < -5.0 or (self.lo - self.mean) / self.std > 5.0:
            raise DispersionError(f"{where}: [lo, hi] = [{self.lo!r}, {self.hi!r}] lies more than 5 std "
                                  f"from the mean {self.mean!r}: almost no mass left to sample")


@dataclass(frozen=True)
class Uniform(_Drawn):
    lo: float
    hi: float

    def numbers(self):
        return (self.lo, self.hi)

    @staticmethod
    def draw(numbers, key, dtype):
        lo, hi = numbers
        return jax.random.uniform(key, (), dtype, minval=lo, maxval=hi)

    @staticmethod
    def centre(numbers):
        return 0.5 * (numbers[0] + numbers[1])

    @staticmethod
    def shifted(numbers, d):
        return (numbers[0] + d, numbers[1] + d)

    def support(self):
        return self.lo, self.hi

    def spread(self):
        return (self.hi - self.lo) / math.sqrt(12.0)

    def _check(self, where):
        _finite(where, lo=self.lo, hi=self.hi)
        if not self.lo < self.hi:
            raise DispersionError(f"{where}: lo = {self.lo!r} must be below hi = {self.hi!r} "
                                  "(use Fixed for a single value)")


@dataclass(frozen=True)
class Fixed(_Drawn):
    value: float

    def numbers(self):
        return (self.value,)

    @staticmethod
    def draw(numbers, key, dtype):
        return jnp.asarray(numbers[0], dtype)

    @staticmethod
    def centre(numbers):
        return numbers[0]

    @staticmethod
    def shifted(numbers, d):
        return (numbers[0] + d,)

    def support(self):
        return self.value, self.value

    def spread(self):
        return 0.0

    def _check(self, where):
        _finite(where, value=self.value)


Distribution = Normal | TruncatedNormal | Uniform | Fixed
_KINDS = {"normal": (Normal, ("mean", "std")),
          "truncated_normal": (TruncatedNormal, ("mean", "std", "lo", "hi")),
          "uniform": (Uniform, ("lo", "hi")),
          "fixed": (Fixed, ("value",))}


def _finite(where, **values):
    for name, v in values.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise DispersionError(f"{where}.{name} = {v!r}: expected a finite number")


def describe(dist) -> str:
    """Short text of a distribution, e.g. 'normal(32700, 330)'."""
    if isinstance(dist, Normal):
        return f"normal(mean {dist.mean:g}, std {dist.std:g})"
    if isinstance(dist, TruncatedNormal):
        return f"truncated normal(mean {dist.mean:g}, std {dist.std:g}, [{dist.lo:g}, {dist.hi:g}])"
    if isinstance(dist, Uniform):
        return f"uniform[{dist.lo:g}, {dist.hi:g}]"
    return f"fixed {dist.value:g}"


# ---------------------------------------------------------------- scenario paths

def _field_meta(scenario, path):
    """(dataclass field, current value) at a 'part.field' path, or a DispersionError."""
    parts = path.split(".")
    if len(parts) != 2:
        raise DispersionError(f"{path}: expected a path 'part.field', e.g. 'vehicle.mass_kg'")
    part_name, name = parts
    part_fields = {f.name: f for f in dataclasses.fields(Scenario)}
    if part_name not in part_fields:
        raise DispersionError(_unknown(path, part_name, list(part_fields), "part"))
    part = getattr(scenario, part_name)
    if part is None:
        raise DispersionError(f"{path}: the scenario's [{part_name}] is switched off; "
                              "nothing to disperse")
    fields = {f.name: f for f in dataclasses.fields(part)}
    if name not in fields:
        raise DispersionError(_unknown(path, name, list(fields), "field"))
    f = fields[name]
    if f.metadata.get("static", False) or f.type is not float:
        raise DispersionError(f"{path}: only float fields can be dispersed; this one fixes the "
                              "model's structure (a count, an option or the time grid)")
    return f, getattr(part, name)


def _unknown(path, key, allowed, what):
    hint = difflib.get_close_matches(key, allowed, n=1)
    did_you_mean = f" (did you mean '{hint[0]}'?)" if hint else ""
    return f"{path}: unknown {what} '{key}'{did_you_mean}; allowed: {', '.join(allowed)}"


def set_path(scenario, path, value):
    """The scenario with one 'part.field' replaced (works with traced values)."""
    part_name, name = path.split(".")
    part = dataclasses.replace(getattr(scenario, part_name), **{name: value})
    return dataclasses.replace(scenario, **{part_name: part})


def get_path(scenario, path):
    part_name, name = path.split(".")
    return getattr(getattr(scenario, part_name), name)


def path_salt(path: str) -> int:
    """The stable integer each field's draw is folded with (CRC-32 of its path)."""
    return zlib.crc32(path.encode()) & 0x7FFFFFFF


# ---------------------------------------------------------------- the set of dispersions

@dataclass(frozen=True)
class Dispersions:
    """Distributions by scenario path, plus each one's source or reason (optional)."""
    fields: dict
    sources: dict = dataclasses.field(default_factory=dict)

    def __init__(self, fields, sources=None):
        object.__setattr__(self, "fields", dict(sorted(fields.items())))
        object.__setattr__(self, "sources", dict(sources or {}))
        for path, dist in self.fields.items():
            if not isinstance(dist, (Normal, TruncatedNormal, Uniform, Fixed)):
                raise DispersionError(f"{path}: expected Normal, TruncatedNormal, Uniform or Fixed; "
                                      f"got {type(dist).__name__}")
            dist._check(path)

    def __hash__(self):
        return hash(tuple(self.fields.items()))

    @property
    def paths(self):
        return tuple(self.fields)

    def check(self, scenario):
        """Refuse fields the scenario lacks and spreads that leave a field's physical range."""
        for path, dist in self.fields.items():
            s_lo, s_hi = dist.support()
            reach = (f" at {NORMAL_REACH_STD:g} std" if isinstance(dist, Normal) else "")
            hint = ("; truncate it: TruncatedNormal(mean, std, lo, hi) with lo, hi inside the range"
                    if isinstance(dist, Normal) else "; keep its bounds inside the range")
            check_reach(scenario, path, s_lo, s_hi, describe(dist), reach, hint)

    def sample(self, key, dtype=jnp.float32):
        """{path: value} for one sample's key (works under jit and vmap over keys)."""
        return sample_numbers(self.structure, {p: d.numbers() for p, d in self.fields.items()}, key, dtype)

    @property
    def structure(self):
        """((path, distribution type), ...): what a program compiled by `sample_numbers` depends
        on. The distributions' numbers are its arguments (`numbers`), so a new mean or spread
        reuses the compiled program."""
        return tuple((p, type(d)) for p, d in self.fields.items())

    def numbers(self, dtype=jnp.float32):
        """{path: the numbers its distribution draws with, as arrays of `dtype`}."""
        return {p: tuple(jnp.asarray(v, dtype) for v in d.numbers()) for p, d in self.fields.items()}

    def apply(self, scenario, values):
        for p, v in values.items():
            scenario = set_path(scenario, p, v)
        return scenario

    def spreads(self):
        """{path: standard deviation} of each distribution (0 for Fixed)."""
        return {p: d.spread() for p, d in self.fields.items()}


def check_reach(scenario, path, s_lo, s_hi, what, reach="", hint="", error=DispersionError):
    """Refuse, naming the path, values [s_lo, s_hi] that `what` (a distribution's text) can
    reach outside the field's physical range, or at whose ends the scenario is refused."""
    f, _ = _field_meta(scenario, path)
    lo, hi = f.metadata["range"]
    lo_open = f.metadata.get("lo_open", False)
    below = s_lo <= lo if lo_open else s_lo < lo
    if below or s_hi > hi:
        opener = "(" if lo_open else "["
        raise error(f"{path}: {what} reaches [{s_lo:g}, {s_hi:g}]{reach}, outside the "
                    f"allowed range {opener}{lo:g}, {hi:g}]{hint}")
    for v in (s_lo, s_hi):
        try:
            validate(set_path(scenario, path, float(v)))
        except ScenarioError as e:
            raise error(f"{path}: at {v:g}, the edge of {what}, the scenario "
                        f"is refused: {e}") from None


def sample_numbers(structure, numbers, key, dtype=jnp.float32):
    """`Dispersions.sample` with the distributions' numbers as (traceable) arguments:
    structure from `Dispersions.structure`, numbers from `Dispersions.numbers`. Draws the
    same values as `sample` of those dispersions (the same operations on the same numbers
    rounded to `dtype`)."""
    return {p: cls.draw(numbers[p], jax.random.fold_in(key, path_salt(p)), dtype) for p, cls in structure}


def dispersions_from_dict(data, where="dispersions"):
    """Dispersions from parsed TOML: {part: {field: {dist: ..., params..., source: ...}}}."""
    if not isinstance(data, dict):
        raise DispersionError(f"{where}: expected tables [part.field]")
    fields, sources = {}, {}
    for part, table in data.items():
        if not isinstance(table, dict):
            raise DispersionError(f"{part}: expected tables [{part}.<field>], got {table!r}")
        for name, entry in table.items():
            path = f"{part}.{name}"
            if not isinstance(entry, dict):
                raise DispersionError(f"{path}: expected a table with 'dist' and its parameters, "
                                      f"got {entry!r}")
            kind = entry.get("dist")
            if kind not in _KINDS:
                raise DispersionError(f"{path}.dist = {kind!r}: expected one of {', '.join(_KINDS)}")
            cls, params = _KINDS[kind]
            extra = set(entry) - set(params) - {"dist", "source"}
            if extra:
                raise DispersionError(f"{path}: unexpected key(s) {', '.join(sorted(extra))} for "
                                      f"dist = \"{kind}\" (it takes {', '.join(params)})")
            missing = [p for p in params if p not in entry]
            if missing:
                raise DispersionError(f"{path}: dist = \"{kind}\" needs {', '.join(missing)}")
            _finite(path, **{p: entry[p] for p in params})
            fields[path] = cls(*(float(entry[p]) for p in params))
            if "source" in entry:
                if not isinstance(entry["source"], str):
                    raise DispersionError(f"{path}.source: expected a string")
                sources[path] = entry["source"]
    return Dispersions(fields, sources)


def load_dispersions(path, scenario=None) -> Dispersions:
    """Read dispersions from a TOML file and check them against `scenario` (default: the
    default scenario); every refusal names the key."""
    from .scenario import default_scenario
    data, shown = read_toml(path, DispersionError)
    try:
        disp = dispersions_from_dict(data)
        disp.check(default_scenario() if scenario is None else scenario)
    except ScenarioError as e:
        raise DispersionError(f"{e} (in {shown})") from None
    return disp


def dispersions_to_toml(disp: Dispersions) -> str:
    lines = []
    for path, dist in disp.fields.items():
        kind = next(k for k, (cls, _) in _KINDS.items() if isinstance(dist, cls))
        lines.append(f"[{path}]")
        lines.append(f'dist = "{kind}"')
        for p in _KINDS[kind][1]:
            lines.append(f"{p} = {getattr(dist, p)!r}")
        if path in disp.sources:
            src = disp.sources[path].replace("\\", "\\\\").replace('"', '\\"')
            lines.append(f'source = "{src}"')
        lines.append("")
    return "\n".join(lines)


def default_dispersions() -> Dispersions:
    """The shipped dispersions (`airlaunch_jax/data/default_dispersions.toml`)."""
    ref = resources.files("airlaunch_jax").joinpath("data/default_dispersions.toml")
    with resources.as_file(ref) as p:
        return load_dispersions(p)

"""Observations of drops: `Experiment`, its `Series` and `Statement`s, and their TOML file.

An experiment is one drop: the scenario it flew (overrides by path on a base scenario), time
series of trajectory channels measured during it (times, values, each point's noise std), and
statements on its metrics (a value +- std, or an interval with a soft edge, as a report
states an outcome: "the ignition pitch lies in 75-90 deg").

The file (`load_experiments`) is TOML:

    [[experiment]]
    name = "drop-1"
    source = "where the data come from"
    scenario = { carrier.pitch_deg = 5.0, chute.drag_area_m2 = 3.0 }

    [[experiment.series]]
    channel = "pitch_deg"        # a Trajectory channel: CHANNELS
    csv = "drop1_pitch.csv"      # columns t_s, value and optionally std (a header row names them)
    std = 0.5                    # the noise std when the file has no std column
    # or inline: times_s = [...], values = [...]

    [[experiment.statement]]
    metric = "ignition_pitch_deg"   # a Metrics field: metrics.NAMES
    lo = 75.0
    hi = 90.0
    edge = 1.0                      # soft edge; or value = ... and std = ...

Every refusal names the experiment, the key and the value (`ExperimentError`), before anything
is traced: an unknown channel or metric, times outside the simulated span or not increasing,
a std that is not positive, a NaN, an override of a path that is not a float field.
"""
import csv
import math
import os
from dataclasses import dataclass, field

import numpy as np

from ..model.dispersions import DispersionError, _field_meta, _unknown, set_path
from ..model.validation import ScenarioError, validate
from ..sim.metrics import NAMES as METRICS
from ..io.toml_file import read_toml

# the scalar channels of a Trajectory that a series may observe
CHANNELS = ("pitch_deg", "pitch_rate_dps", "pallet_distance_m", "separation_m", "ceiling_clearance_m",
            "altitude_m", "riser_tension_n")


class ExperimentError(ScenarioError):
    """An experiment or its file that is malformed or names what the model does not have."""


@dataclass(frozen=True)
class Series:
    """One channel measured at increasing times, with each point's noise std."""
    channel: str
    times_s: np.ndarray
    values: np.ndarray
    std: np.ndarray

    def __init__(self, channel, times_s, values, std, where="series"):
        if channel not in CHANNELS:
            raise ExperimentError(_unknown(f"{where}.channel", channel, list(CHANNELS), "channel"))
        t = np.asarray(times_s, dtype=float).ravel()
        y = np.asarray(values, dtype=float).ravel()
        s = np.broadcast_to(np.asarray(std, dtype=float), y.shape).copy() if y.size else y.copy()
        if t.size == 0:
            raise ExperimentError(f"{where} ({channel}): no points")
        if y.shape != t.shape:
            raise ExperimentError(f"{where} ({channel}): {t.size} times but {y.size} values")
        for name, arr in (("times_s", t), ("values", y), ("std", s)):
            bad = np.flatnonzero(~np.isfinite(arr))
            if bad.size:
                raise ExperimentError(f"{where} ({channel}).{name}[{bad[0]}] = {float(arr[bad[0]])!r}: "
                                      "expected a finite number")
        step = np.flatnonzero(np.diff(t) <= 0.0)
        if step.size:
            i = step[0] + 1
            raise ExperimentError(f"{where} ({channel}).times_s[{i}] = {float(t[i])!r} does not increase "
                                  f"(the point before is at {float(t[i - 1])!r})")
        low = np.flatnonzero(s <= 0.0)
        if low.size:
            raise ExperimentError(f"{where} ({channel}).std[{low[0]}] = {float(s[low[0]])!r}: must be > 0")
        for name, value in (("channel", channel), ("times_s", t), ("values", y), ("std", s)):
            object.__setattr__(self, name, value)

    def __hash__(self):
        return hash((self.channel, self.times_s.tobytes(), self.values.tobytes(), self.std.tobytes()))

    def __eq__(self, other):
        return isinstance(other, Series) and hash(self) == hash(other)


@dataclass(frozen=True)
class Statement:
    """A statement on one metric: `value` +- `std`, or within [lo, hi] with a soft `edge`.

    An interval's residual is softplus((lo - m) / edge) + softplus((m - hi) / edge): about zero
    well inside, and (d / edge) at a distance d outside, so beyond its bounds it weighs like a
    normal of std `edge`."""
    metric: str
    value: float | None = None
    std: float | None = None
    lo: float | None = None
    hi: float | None = None
    edge: float | None = None
    where: str = field(default="statement", compare=False)

    def __post_init__(self):
        w = f"{self.where} ({self.metric})"
        if self.metric not in METRICS:
            raise ExperimentError(_unknown(f"{self.where}.metric", self.metric, list(METRICS), "metric"))
        point = self.value is not None or self.std is not None
        interval = self.lo is not None or self.hi is not None or self.edge is not None
        if point == interval:
            raise ExperimentError(f"{w}: give either value and std, or lo, hi and edge")
        names = ("value", "std") if point else ("lo", "hi", "edge")
        for name in names:
            v = getattr(self, name)
            if v is None or isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ExperimentError(f"{w}.{name} = {v!r}: expected a finite number")
        spread = self.std if point else self.edge
        if not spread > 0.0:
            raise ExperimentError(f"{w}.{'std' if point else 'edge'} = {spread!r}: must be > 0")
        if not point and not self.lo < self.hi:
            raise ExperimentError(f"{w}.lo = {self.lo!r} must be below hi = {self.hi!r}")

    @property
    def is_interval(self):
        return self.lo is not None

    def describe(self):
        if self.is_interval:
            return f"{self.metric} in [{self.lo:g}, {self.hi:g}] (edge {self.edge:g})"
        return f"{self.metric} = {self.value:g} +- {self.std:g}"


@dataclass(frozen=True)
class Experiment:
    """One drop: overrides by path on the base scenario, observed series and statements."""
    name: str
    overrides: dict = field(default_factory=dict)
    series: tuple = ()
    statements: tuple = ()
    source: str = ""

    def __post_init__(self):
        object.__setattr__(self, "overrides", {p: float(v) if isinstance(v, (int, float)) and not
                                               isinstance(v, bool) else v for p, v in self.overrides.items()})
        object.__setattr__(self, "series", tuple(self.series))
        object.__setattr__(self, "statements", tuple(self.statements))
        if not self.series and not self.statements:
            raise ExperimentError(f"experiment {self.name!r}: observes nothing (no series, no statement)")

    def __hash__(self):
        return hash((self.name, tuple(sorted(self.overrides.items())), self.series, self.statements))

    def scenario(self, base):
        """The scenario this drop flew: `base` with the overrides."""
        for p, v in self.overrides.items():
            base = set_path(base, p, v)
        return base

    def count(self):
        """The number of residuals: the series' points and the statements."""
        return sum(s.times_s.size for s in self.series) + len(self.statements)


def check_experiments(experiments, scenario, calibrated=()):
    """Refuse overrides that are not float fields or leave their ranges, overrides of a
    calibrated path, and series times outside the simulated span; each error names the
    experiment and the key."""
    if not experiments:
        raise ExperimentError("experiments: none given")
    names = [e.name for e in experiments]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ExperimentError(f"experiment {dup[0]!r}: the name is used twice")
    span = scenario.sim.duration_s
    for e in experiments:
        where = f"experiment {e.name!r}"
        for p, v in e.overrides.items():
            try:
                _field_meta(scenario, p)
            except DispersionError as err:
                raise ExperimentError(f"{where}.scenario.{err}") from None
            if isinstance(v, bool) or not isinstance(v, float) or not math.isfinite(v):
                raise ExperimentError(f"{where}.scenario.{p} = {v!r}: expected a finite number")
            if p in calibrated:
                raise ExperimentError(f"{where}.scenario.{p} = {v!r}: the path is calibrated; an "
                                      "experiment cannot also fix it")
        try:
            validate(e.scenario(scenario))
        except ScenarioError as err:
            raise ExperimentError(f"{where}: {err}") from None
        for s in e.series:
            if s.times_s[0] < 0.0 or s.times_s[-1] > span:
                bad = float(s.times_s[0] if s.times_s[0] < 0.0 else s.times_s[-1])
                raise ExperimentError(f"{where}, series {s.channel}: time {bad!r} s is outside the simulated "
                                      f"span [0, {span:g}] s (scenario.sim.duration_s)")


# ---------------------------------------------------------------- the file

def _number_list(where, value):
    if not isinstance(value, list) or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                              for v in value):
        raise ExperimentError(f"{where} = {value!r}: expected a list of numbers")
    return np.asarray(value, dtype=float)


def _read_csv(where, path):
    try:
        with open(path, newline="") as fh:
            rows = [r for r in csv.reader(fh) if r and not r[0].lstrip().startswith("#")]
    except OSError as e:
        raise ExperimentError(f"{where}: cannot read {path}: {e.strerror}") from None
    if not rows:
        raise ExperimentError(f"{where}: {path} is empty")
    header = [h.strip() for h in rows[0]]
    if header[:2] != ["t_s", "value"] or len(header) > 3 or (len(header) == 3 and header[2] != "std"):
        raise ExperimentError(f"{where}: {path}: the header row must be 't_s,value' or 't_s,value,std'; "
                              f"got {','.join(header)!r}")
    try:
        data = np.array([[float(x) for x in r] for r in rows[1:]], dtype=float)
    except ValueError as e:
        raise ExperimentError(f"{where}: {path}: {e}") from None
    if data.ndim != 2 or data.shape[1] != len(header):
        raise ExperimentError(f"{where}: {path}: every row must have {len(header)} columns")
    return data


def _series_from_toml(where, table, base_dir):
    allowed = {"channel", "csv", "times_s", "values", "std"}
    extra = set(table) - allowed
    if extra:
        raise ExperimentError(f"{where}: unexpected key(s) {', '.join(sorted(extra))}; allowed: "
                              f"{', '.join(sorted(allowed))}")
    channel = table.get("channel")
    if "csv" in table:
        if "times_s" in table or "values" in table:
            raise ExperimentError(f"{where}: give csv or times_s and values, not both")
        data = _read_csv(where, os.path.join(base_dir, table["csv"]))
        t, y = data[:, 0], data[:, 1]
        if data.shape[1] == 3:
            if "std" in table:
                raise ExperimentError(f"{where}: std is given twice (the file has a std column)")
            std = data[:, 2]
        elif "std" in table:
            std = table["std"]
        else:
            raise ExperimentError(f"{where}: no std (a std column in the file, or std = ...)")
    else:
        t = _number_list(f"{where}.times_s", table.get("times_s"))
        y = _number_list(f"{where}.values", table.get("values"))
        if "std" not in table:
            raise ExperimentError(f"{where}: no std")
        std = table["std"]
        std = _number_list(f"{where}.std", std) if isinstance(std, list) else std
    if isinstance(std, bool) or not isinstance(std, (int, float, np.ndarray)):
        raise ExperimentError(f"{where}.std = {std!r}: expected a number")
    return Series(channel, t, y, std, where=where)


def _flatten(where, table, prefix=""):
    out = {}
    for k, v in table.items():
        path = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(where, v, path + "."))
        else:
            out[path] = v
    return out


def experiments_from_dict(data, base_dir="."):
    """Experiments from parsed TOML ({"experiment": [tables]})."""
    extra = set(data) - {"experiment"}
    if extra:
        raise ExperimentError(f"{sorted(extra)[0]}: unknown table; the file holds [[experiment]] tables")
    tables = data.get("experiment")
    if not isinstance(tables, list) or not tables:
        raise ExperimentError("experiment: expected one or more [[experiment]] tables")
    out = []
    for i, table in enumerate(tables):
        name = table.get("name", f"#{i + 1}")
        where = f"experiment {name!r}"
        allowed = {"name", "source", "scenario", "series", "statement"}
        extra = set(table) - allowed
        if extra:
            raise ExperimentError(f"{where}: unexpected key(s) {', '.join(sorted(extra))}; allowed: "
                                  f"{', '.join(sorted(allowed))}")
        overrides = _flatten(where, table.get("scenario", {}))
        series = [_series_from_toml(f"{where}, series {j + 1}", s, base_dir)
                  for j, s in enumerate(table.get("series", []))]
        statements = []
        for j, s in enumerate(table.get("statement", [])):
            w = f"{where}, statement {j + 1}"
            extra = set(s) - {"metric", "value", "std", "lo", "hi", "edge", "source"}
            if extra:
                raise ExperimentError(f"{w}: unexpected key(s) {', '.join(sorted(extra))}")
            statements.append(Statement(s.get("metric"), s.get("value"), s.get("std"), s.get("lo"),
                                        s.get("hi"), s.get("edge"), where=w))
        out.append(Experiment(str(name), overrides, tuple(series), tuple(statements),
                              str(table.get("source", ""))))
    return tuple(out)


def load_experiments(path, scenario=None):
    """Read experiments from a TOML file (CSV series relative to it) and check them against
    `scenario` (default: the default scenario)."""
    from ..model.scenario import default_scenario
    data, shown = read_toml(path, ExperimentError)
    try:
        exps = experiments_from_dict(data, os.path.dirname(os.path.abspath(shown)))
        check_experiments(exps, default_scenario() if scenario is None else scenario)
    except ScenarioError as e:
        raise ExperimentError(f"{e} (in {shown})") from None
    return exps

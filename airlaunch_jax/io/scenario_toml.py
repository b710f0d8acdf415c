"""Scenarios as TOML files: `save_scenario` writes one, `load_scenario` reads it back.

The file has one table per part of the `Scenario` (`[carrier]`, `[hold]`, `[vehicle]`,
`[aero]`, `[chute]`, `[sim]`) whose keys are the field names, units included
(`pitch_deg`, `drag_area_m2`). A missing table or key takes the built-in default; the
optional parts (`aero`, `chute`) are switched off with `enabled = false`. Floats are
written with `repr`, so a save and a load give back the identical scenario.

The file shipped as `airlaunch_jax/data/default_scenario.toml` is the default scenario
written by `save_scenario(default_scenario(), path)`; copy it as a starting point.
"""
import dataclasses
import difflib
import enum
import os
import types
import typing

from ..model.scenario import Scenario
from ..model.validation import ScenarioError, validate
from .toml_file import read_toml

_HEADER = ("# airlaunch_jax scenario: one extraction of a launch vehicle from a cargo hold.\n"
           "# Keys carry their units; a missing key takes the default; comments give the allowed\n"
           "# range and the source. Load with airlaunch_jax.load_scenario(path).\n")


def _parts():
    """(name, class, optional) for each part of a Scenario, in field order."""
    out = []
    for f in dataclasses.fields(Scenario):
        tp = f.type
        optional = False
        if isinstance(tp, types.UnionType) or typing.get_origin(tp) is typing.Union:
            args = [a for a in typing.get_args(tp) if a is not type(None)]
            optional = len(args) < len(typing.get_args(tp))
            (tp,) = args
        out.append((f.name, tp, optional))
    return out


# ----------------------------------------------------------------------------- writing

def _toml_string(s):
    out = ['"']
    for ch in s:
        if ch == '"':
            out.append('\\"')
        elif ch == "\\":
            out.append("\\\\")
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04X}")
        else:
            out.append(ch)
    out.append('"')
    return "".join(out)


def _format_value(where, tp, value):
    if where == "aero.wake":
        return _toml_string("analytic" if value is None else (value.name or "unnamed fitted wake"))
    try:
        if isinstance(tp, type) and issubclass(tp, enum.Enum):
            return _toml_string(tp(value).value)
        if tp is bool:
            return "true" if bool(value) else "false"
        if tp is int:
            return str(int(value))
        if tp is float:
            return repr(float(value))   # 'inf' and 'nan' are spelled the same in TOML
    except (TypeError, ValueError) as e:
        raise ScenarioError(f"{where}: cannot write {value!r} as {tp.__name__}: {e}") from None
    raise ScenarioError(f"{where}: fields of type {tp!r} cannot be written to TOML")


def _comment(f):
    meta = f.metadata
    bits = []
    lo, hi = meta.get("range", (None, None))
    if lo is not None:
        bits.append(f"{'(' if meta.get('lo_open') else '['}{lo:g}, {hi:g}]")
    if isinstance(f.type, type) and issubclass(f.type, enum.Enum):
        bits.append("one of " + ", ".join(_toml_string(m.value) for m in f.type))
    if meta.get("source"):
        bits.append(str(meta["source"]))
    text = "; ".join(bits)
    text = "".join(ch if ch >= " " or ch == "\t" else " " for ch in text)
    return f"  # {text}" if text else ""


def scenario_to_toml(scenario):
    """The TOML text of a scenario (what `save_scenario` writes)."""
    if not isinstance(scenario, Scenario):
        raise ScenarioError(f"scenario: expected a Scenario, got {type(scenario).__name__}")
    lines = [_HEADER]
    for name, cls, optional in _parts():
        part = getattr(scenario, name)
        lines.append(f"[{name}]")
        if part is None:
            lines.append("enabled = false")
            lines.append("")
            continue
        if optional:
            lines.append("enabled = true")
        for f in dataclasses.fields(cls):
            value = _format_value(f"{name}.{f.name}", f.type, getattr(part, f.name))
            lines.append(f"{f.name} = {value}{_comment(f)}")
        lines.append("")
    return "\n".join(lines)


def save_scenario(scenario, path):
    """Write `scenario` to `path` as TOML; `load_scenario(path)` gives it back exactly."""
    text = scenario_to_toml(scenario)
    with open(path, "w", encoding="utf-8", newline="\n") as fh:
        fh.write(text)


# ----------------------------------------------------------------------------- reading

def _toml_type(value):
    if isinstance(value, bool):
        return "boolean"
    if isinstance(value, int):
        return "integer"
    if isinstance(value, float):
        return "float"
    if isinstance(value, str):
        return "string"
    if isinstance(value, list):
        return "array"
    if isinstance(value, dict):
        return "table"
    return type(value).__name__


def _unknown(where, key, allowed):
    hint = difflib.get_close_matches(key, allowed, n=1)
    did_you_mean = f" (did you mean {hint[0]!r}?)" if hint else ""
    return f"{where}: unknown key{did_you_mean}; allowed: {', '.join(allowed)}"


def _convert(where, tp, value):
    """A TOML value as the field's Python type, or ScenarioError naming `where`."""
    got = f"got {_toml_type(value)} {value!r}"
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        allowed = ", ".join(repr(m.value) for m in tp)
        if not isinstance(value, str):
            raise ScenarioError(f"{where}: expected a string, one of {allowed}; {got}")
        for member in tp:
            if member.value == value:
                return member
        raise ScenarioError(f"{where}: unknown value {value!r}; allowed: {allowed}")
    if tp is bool:
        if not isinstance(value, bool):
            raise ScenarioError(f"{where}: expected true or false; {got}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(f"{where}: expected an integer; {got}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ScenarioError(f"{where}: expected a number (float); {got}")
        try:
            return float(value)
        except OverflowError:
            raise ScenarioError(f"{where}: {value!r} is too large for a float") from None
    raise ScenarioError(f"{where}: fields of type {tp!r} cannot be read from TOML")


def _wake_from_toml(where, value, base_dir):
    """aero.wake: "analytic", "cfd" (the shipped fit) or a fitted wake's .npz path (relative to
    the scenario file's folder)."""
    from ..wake.fit import WakeTableError, load_fitted_wake, shipped_wake
    if not isinstance(value, str):
        raise ScenarioError(f"{where}: expected a string, \"analytic\", \"cfd\" or a fitted wake's .npz "
                            f"path; got {_toml_type(value)} {value!r}")
    if value == "analytic":
        return None
    if value == "cfd":
        return shipped_wake()
    path = value if os.path.isabs(value) or base_dir is None else os.path.join(base_dir, value)
    if not os.path.exists(path):
        raise ScenarioError(f"{where}: no fitted wake file {value!r} (looked for {path}); expected "
                            "\"analytic\", \"cfd\" or the path of a file written by `airlaunch fit-wake`")
    try:
        return load_fitted_wake(path, name=value)
    except WakeTableError as e:
        raise ScenarioError(f"{where}: {e}") from None


def _build_part(name, cls, optional, table, base_dir=None):
    """The part from its table: None when disabled, defaults for missing keys."""
    if not isinstance(table, dict):
        raise ScenarioError(f"{name}: expected a table [{name}]; got {_toml_type(table)} {table!r}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    allowed = (["enabled"] if optional else []) + list(fields)
    enabled = True
    kwargs = {}
    for key, value in table.items():
        where = f"{name}.{key}"
        if optional and key == "enabled":
            enabled = _convert(where, bool, value)
        elif key in fields and fields[key].metadata.get("toml") == "wake":
            kwargs[key] = _wake_from_toml(where, value, base_dir)
        elif key in fields:
            kwargs[key] = _convert(where, fields[key].type, value)
        else:
            raise ScenarioError(_unknown(where, key, allowed))
    return cls(**kwargs) if enabled else None


def scenario_from_dict(data, base_dir=None):
    """A Scenario from the parsed TOML tables (checked for names and types, not ranges);
    base_dir: where relative file names (aero.wake) are looked up."""
    parts = _parts()
    names = [name for name, _, _ in parts]
    for key in data:
        if key not in names:
            hint = difflib.get_close_matches(key, names, n=1)
            did_you_mean = f" (did you mean [{hint[0]}]?)" if hint else ""
            raise ScenarioError(f"{key}: unknown table{did_you_mean}; allowed: {', '.join(names)}")
    defaults = Scenario()
    kwargs = {}
    for name, cls, optional in parts:
        kwargs[name] = (_build_part(name, cls, optional, data[name], base_dir) if name in data
                        else getattr(defaults, name))
    return Scenario(**kwargs)


def load_scenario(path) -> Scenario:
    """Read a scenario from a TOML file and validate it.

    Unknown tables or keys, values of the wrong type and values outside a field's range
    raise `ScenarioError` naming the key (and, for ranges, the value and allowed range).
    """
    data, shown = read_toml(path, ScenarioError)
    try:
        scenario = scenario_from_dict(data, os.path.dirname(os.path.abspath(shown)))
        validate(scenario)
    except ScenarioError as e:
        raise ScenarioError(f"{e} (in {shown})") from None
    return scenario

"""Print the defaults table of docs/physics.md from the scenario's field metadata.

    python docs/defaults_table.py            # print the table
    python docs/defaults_table.py --write    # replace the table in docs/physics.md
"""
import dataclasses
import enum
import os
import sys

from airlaunch_jax.model.scenario import CarrierMotion, Scenario, Slosh

OPTIONAL_PARTS = {"carrier_motion": CarrierMotion, "slosh": Slosh}

UNITS = (("_npm2", "N/m per m"), ("_nspm2", "N s/m per m"), ("_npm", "N/m"), ("_nspm", "N s/m"), ("_mps", "m/s"), ("_kg", "kg"), ("_m2", "m^2"),
         ("_deg", "deg"), ("_s", "s"), ("_n", "N"), ("_m", "m"))


def _unit(name, value):
    if isinstance(value, enum.Enum):
        return "-"
    if value is None or not isinstance(value, (int, float, enum.Enum)):
        return "-"
    if isinstance(value, int):
        return "count"
    return next((u for suffix, u in UNITS if name.endswith(suffix)), "-")


def rows():
    s = Scenario()
    for part in dataclasses.fields(s):
        obj = getattr(s, part.name)
        if obj is None:            # an option off by default: its fields as they are when switched on
            obj = OPTIONAL_PARTS[part.name]()
        for f in dataclasses.fields(obj):
            v, meta = getattr(obj, f.name), f.metadata
            lo, hi = meta.get("range", (None, None))
            if meta.get("toml") == "wake":
                shown = '`"analytic"`' if v is None else f'`"{v.name}"`'
            else:
                shown = f"`{v.value}`" if isinstance(v, enum.Enum) else f"{v:g}"
            rng = "-" if lo is None else f"{'(' if meta.get('lo_open') else '['}{lo:g}, {hi:g}]"
            static = " (static)" if meta.get("static") else ""
            yield (f"| `{part.name}.{f.name}`{static} | {shown} | {_unit(f.name, v)} | {rng} "
                   f"| {meta['source']} |")


def table():
    return "\n".join(["| field | default | unit | range | source |", "|---|---|---|---|---|", *rows()])


def write(path):
    text = open(path).read()
    start = text.index("| field | default | unit | range | source |")
    end = start
    lines = text[start:].splitlines(keepends=True)
    for line in lines:
        if not line.startswith("|"):
            break
        end += len(line)
    with open(path, "w") as f:
        f.write(text[:start] + table() + "\n" + text[end:])


if __name__ == "__main__":
    doc = os.path.join(os.path.dirname(os.path.abspath(__file__)), "physics.md")
    write(doc) if "--write" in sys.argv else print(table())

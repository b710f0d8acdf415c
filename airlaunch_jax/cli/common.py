"""What the subcommands of the `airlaunch` command share: the scenario argument and the metrics table."""
from ..sim.metrics import FLAGS, NAMES, unit_of


def load_scenario_arg(path_or_none):
    """The scenario a `--scenario` argument names: the TOML file at the path, or the built-in
    default scenario when none is given. Raises ScenarioError or OSError as the loader does."""
    if not path_or_none:
        from .. import default_scenario
        return default_scenario()
    from ..io.scenario_toml import load_scenario
    return load_scenario(path_or_none)


def metrics_table(values):
    """Plain-text table of the metrics: name, value, unit."""
    width = max(len(n) for n in values)
    lines = [f"{'metric':<{width}}  {'value':>12}  unit", "-" * (width + 22)]
    for name in NAMES:
        lines.append(f"{name:<{width}}  {values[name]:>12.4f}  {unit_of(name)}")
    for name in FLAGS:
        lines.append(f"{name:<{width}}  {str(values[name]):>12}")
    return "\n".join(lines)

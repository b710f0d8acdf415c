"""The physics page's defaults table is the scenario's metadata, not a copy that drifts."""
import importlib.util
import os

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_defaults_table_in_physics_page_matches_scenario_metadata():
    spec = importlib.util.spec_from_file_location("defaults_table", os.path.join(ROOT, "docs", "defaults_table.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    page = open(os.path.join(ROOT, "docs", "physics.md")).read()
    table = mod.table()
    assert table.count("\n") > 40
    assert table in page


def test_mjx_page_states_the_tolerances_in_force():
    """docs/mjx.md's tolerance table gives the values `crosscheck.TOLERANCES` applies."""
    from airlaunch_jax.crosscheck.tolerances import TOLERANCES
    page = open(os.path.join(ROOT, "docs", "mjx.md")).read()
    rows = [line for line in page.splitlines() if line.startswith("| `")]
    for name, (kind, tol, reason) in TOLERANCES.items():
        row = next((r for r in rows if f"`{name}`" in r.split("|")[1]), None)
        assert row is not None, f"docs/mjx.md has no tolerance row for {name}"
        stated = row.split("|")[2].strip()
        if kind == "rel":
            assert stated == f"{100 * tol:g} %", (name, stated)
        else:
            assert stated.split()[0] == f"{tol:g}", (name, stated)


def test_readme_pictures_exist_and_are_small():
    """The animations the README shows are in results/, a few MB at most together."""
    readme = open(os.path.join(ROOT, "README.md")).read()
    total = 0
    for name in ("extraction_2d.gif", "extraction_2d.png", "extraction_3d.mp4", "extraction_3d.png"):
        assert f"results/{name}" in readme
        path = os.path.join(ROOT, "results", name)
        assert os.path.getsize(path) > 1000, name
        total += os.path.getsize(path)
    assert total < 4e6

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

"""Notebook 4 runs again on a short span, checked against its stored outputs (tests/_notebooks.py)."""
import pytest

from _notebooks import NOTEBOOKS, check_runs_small

pytest.importorskip("nbformat")
pytest.importorskip("nbclient")


def test_notebook_04_runs_small(monkeypatch):
    check_runs_small(NOTEBOOKS[3], monkeypatch)

"""Notebook 2 runs again on a short span, checked against its stored outputs (tests/_notebooks.py)."""
import pytest

from _notebooks import NOTEBOOKS, check_runs_small

pytest.importorskip("nbformat")
pytest.importorskip("nbclient")


def test_notebook_02_runs_small(monkeypatch):
    check_runs_small(NOTEBOOKS[1], monkeypatch)

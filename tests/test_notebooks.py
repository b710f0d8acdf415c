"""The notebooks are stored executed, and they still run: each is executed again on a short
span (AIRLAUNCH_NOTEBOOK_SMALL=1) and must finish without an error, draw the figures the stored
notebook shows, in the same cells, and print finite numbers where it printed some (the first
notebook here, the others in test_notebook_02_small.py and test_notebook_03_small.py)."""
import os

import pytest

from _notebooks import NOTEBOOKS, NUMBER, _check_executed, _check_figure, _code, _figures, _non_finite_lines, \
    _text, check_runs_small

nbformat = pytest.importorskip("nbformat")
pytest.importorskip("nbclient")


def test_every_notebook_has_its_small_run():
    """Each stored notebook is run again small by a test of its own: adding a notebook without
    its test file fails here."""
    here = os.path.dirname(os.path.abspath(__file__))
    assert NOTEBOOKS and os.path.basename(NOTEBOOKS[0]).startswith("01_")
    for k, path in enumerate(NOTEBOOKS[1:], start=2):
        assert os.path.basename(path).startswith(f"0{k}_"), path
        assert os.path.exists(os.path.join(here, f"test_notebook_0{k}_small.py")), path


@pytest.mark.parametrize("path", NOTEBOOKS, ids=os.path.basename)
def test_notebook_is_stored_executed(path):
    nb = nbformat.read(path, as_version=4)
    name = os.path.basename(path)
    _check_executed(nb, name)
    code = _code(nb)
    figures = [f for cell in code for f in _figures(cell)]
    assert figures, f"{name}: no figure stored"
    for i, f in enumerate(figures):
        _check_figure(f, (name, i))
    printed = [_text(cell) for cell in code]
    assert any(NUMBER.search(t) for t in printed), f"{name}: prints no numbers"
    for cell, text in zip(code, printed):
        assert not _non_finite_lines(text), (name, cell.source[:60], _non_finite_lines(text))




def test_notebook_01_runs_small(monkeypatch):
    check_runs_small(NOTEBOOKS[0], monkeypatch)

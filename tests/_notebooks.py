"""What the notebook tests share: reading a stored notebook's figures and printed text, and
running a notebook again on a short span (AIRLAUNCH_NOTEBOOK_SMALL=1) with its checks. Each
notebook's short run is a test file of its own, so that the two test processes can take
them in parallel (the runs compile for one to two minutes each)."""
import base64
import glob
import io
import os
import re

import numpy as np
import pytest


ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NOTEBOOKS = sorted(glob.glob(os.path.join(ROOT, "notebooks", "*.ipynb")))

NUMBER = re.compile(r"(?<![\w.])[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
NON_FINITE = re.compile(r"(?<![\w.])[-+]?(?:nan|inf|infinity)(?![\w])", re.IGNORECASE)
# Where a small run may print NaN: the exit time (NaN = the cradle never passed the sill) of a
# run whose shortened span ends before the vehicle is out (1 s in notebook 2, and the 3 deg
# case of notebook 1's pitch sweep, which exits at 6.1 s of a 6 s span). Nowhere else, and
# nowhere in the stored (full-length) notebooks.
EXIT_TIME_MAY_BE_NAN = (
    re.compile(r"^\s*'?exit_time_s'?[\s:]"),                      # a metric or quantile row
    re.compile(r"^\W*\(-?[\d.]+, -?[\d.]+, nan, (?:True|False)\)"),  # (pitch, ign. pitch, exit, found)
)


def _code(nb):
    return [c for c in nb.cells if c.cell_type == "code"]


def _text(cell):
    """What a code cell printed (stdout) and the text of its results, figures left out."""
    parts = []
    for o in cell.outputs:
        if o.output_type == "stream" and o.name == "stdout":
            parts.append(o.text)
        elif o.output_type in ("execute_result", "display_data") and "image/png" not in o.data:
            parts.append(o.data.get("text/plain", ""))
    return "\n".join(parts)


def _figures(cell):
    return [o.data["image/png"] for o in cell.outputs
            if o.output_type in ("execute_result", "display_data") and "image/png" in o.data]


def _check_figure(png_b64, where):
    """A decodable PNG of a drawn figure: not a blank (single-colour) image."""
    from matplotlib.image import imread
    data = base64.b64decode(png_b64)
    assert data[:8] == b"\x89PNG\r\n\x1a\n", where
    img = imread(io.BytesIO(data), format="png")
    assert img.ndim == 3 and min(img.shape[:2]) > 100, (where, img.shape)
    background = img[0, 0]
    drawn = np.any(np.abs(img - background) > 1e-3, axis=-1).mean()
    assert drawn > 0.01, (where, drawn)


def _check_executed(nb, name):
    code = _code(nb)
    assert code, name
    # run top to bottom, once, every cell: counts 1, 2, ... in order
    assert [c.get("execution_count") for c in code] == list(range(1, len(code) + 1)), name
    for cell in code:
        assert cell.outputs, (name, cell.source[:60])
        errors = [o for o in cell.outputs if o.get("output_type") == "error"]
        assert not errors, (name, cell.source[:60], [(e.ename, e.evalue) for e in errors])


def _non_finite_lines(text, allowed=()):
    return [line for line in text.splitlines()
            if NON_FINITE.search(line) and not any(p.search(line) for p in allowed)]




def check_runs_small(path, monkeypatch):
    """Run the notebook at `path` small and check it against the stored one: every cell runs in
    order without an error, the stored figures come out again in the same cells, and where it
    printed numbers it prints finite numbers again."""
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    monkeypatch.setenv("AIRLAUNCH_NOTEBOOK_SMALL", "1")
    name = os.path.basename(path)
    stored = nbformat.read(path, as_version=4)
    nb = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                                     resources={"metadata": {"path": os.path.dirname(path)}})
    client.execute()          # raises CellExecutionError on the first failing cell
    _check_executed(nb, name)
    for before, after in zip(_code(stored), _code(nb)):
        where = (name, before.source[:60])
        assert after.source == before.source, where
        # the figures the stored notebook shows come out again, in the same cells
        figures = _figures(after)
        assert len(figures) >= len(_figures(before)), where
        for i, f in enumerate(figures):
            _check_figure(f, where + (i,))
        # where it printed numbers it prints numbers again, and they are finite
        text = _text(after)
        if NUMBER.search(_text(before)):
            assert NUMBER.search(text), (where, text)
        bad = _non_finite_lines(text, EXIT_TIME_MAY_BE_NAN)
        assert not bad, (where, bad)

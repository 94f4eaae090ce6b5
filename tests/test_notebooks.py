"""Execute every notebook in notebooks/ (nbclient, kernel python3); any cell error fails."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
FIGURES = {"energy_landscape": "energy_landscape.png", "solvers": "solvers.png", "tuning": "tuning.png"}


def test_the_three_notebooks_exist():
    assert {p.stem for p in NOTEBOOKS} >= set(FIGURES)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_runs(path, tmp_path, monkeypatch, data_dir):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    # The kernel inherits the environment: this checkout first on the path (not another
    # editable install), figures into a temporary folder (the committed ones stay as they are).
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    monkeypatch.setenv("DYNSLAM_FIGURES", str(tmp_path))
    monkeypatch.setenv("DYNSLAM_NOTEBOOK_QUICK", "1")  # every cell, on less data (the figures are the full run's)
    monkeypatch.setenv("DYNSLAM_DATA", str(data_dir))
    nb = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(nb, kernel_name="python3", timeout=300,
                                     resources={"metadata": {"path": str(path.parent)}})
    client.execute()  # raises CellExecutionError on the first failing cell
    errors = [o for c in nb.cells for o in c.get("outputs", []) if o.get("output_type") == "error"]
    assert not errors
    fig = tmp_path / FIGURES[path.stem]
    assert fig.is_file() and fig.stat().st_size > 1000

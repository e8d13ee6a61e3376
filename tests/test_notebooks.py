"""The notebooks execute top to bottom (in a temporary folder, so they leave nothing behind)."""

from __future__ import annotations

import shutil
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOKS = sorted((Path(__file__).parents[1] / "notebooks").glob("*.ipynb"))


def test_there_are_notebooks():
    assert [p.name for p in NOTEBOOKS] == [
        "01_paper_reproduction.ipynb",
        "02_allegro_hybrid_closure.ipynb",
        "03_grasp_quality_and_batches.ipynb",
    ]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_executes(path, tmp_path):
    copy = tmp_path / path.name
    shutil.copy(path, copy)
    nb = nbformat.read(copy, as_version=4)
    assert not any(cell.get("outputs") for cell in nb.cells if cell.cell_type == "code"), \
        "notebooks are committed without outputs"
    assert nb.cells[0].cell_type == "markdown" and "strategy" in nb.cells[0].source.lower()
    # A cell that runs longer than 90 s fails the test (every notebook takes well under a minute).
    NotebookClient(nb, timeout=90, kernel_name="python3",
                   resources={"metadata": {"path": str(tmp_path)}}).execute()
    errors = [out for cell in nb.cells if cell.cell_type == "code"
              for out in cell.get("outputs", []) if out.get("output_type") == "error"]
    assert not errors

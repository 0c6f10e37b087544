"""Committed notebooks carry no outputs, no execution counts, and a `parameters` cell.

Outputs are made when the book is built; committing them would put stale numbers (and the
logs' data, as images) into the repository, and papermill needs the tagged cell to set `walks`.
"""
from pathlib import Path

import nbformat
import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted([*ROOT.glob("chapters/*.ipynb"), *ROOT.glob("book/**/*.ipynb")])
IDS = [str(p.relative_to(ROOT)) for p in NOTEBOOKS]


def test_there_are_notebooks():
    assert NOTEBOOKS, "no notebook found in chapters/"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=IDS)
def test_no_outputs(path):
    nb = nbformat.read(path, as_version=4)
    dirty = [i for i, c in enumerate(nb.cells) if c.cell_type == "code" and c.get("outputs")]
    assert not dirty, f"{path.name}: code cells {dirty} have outputs; clear them before committing"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=IDS)
def test_no_execution_counts(path):
    nb = nbformat.read(path, as_version=4)
    counted = [i for i, c in enumerate(nb.cells) if c.cell_type == "code" and c.get("execution_count") is not None]
    assert not counted, f"{path.name}: code cells {counted} have execution counts; clear them before committing"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=IDS)
def test_first_code_cell_is_parameters(path):
    nb = nbformat.read(path, as_version=4)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code, f"{path.name}: no code cell"
    tags = code[0].metadata.get("tags", [])
    assert "parameters" in tags, f"{path.name}: the first code cell is not tagged 'parameters' (tags: {tags})"
    assert "walks" in code[0].source, f"{path.name}: the parameters cell does not set `walks`"

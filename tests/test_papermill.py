"""Every chapter runs on one chosen walk through its parameters cell, with papermill.

    papermill chapters/<chapter>.ipynb out.ipynb -p walks <id>

Each chapter is run on the thesis walk and on one walk with fewer streams (the Oxford trace has an
accelerometer only), in a temporary folder, with the venv's own kernel.
"""
from __future__ import annotations

import sys
from pathlib import Path

import nbformat
import pytest

ROOT = Path(__file__).resolve().parents[1]
CHAPTERS = sorted((ROOT / "chapters").glob("[0-9][0-9]_*.ipynb"))
#: The thesis walk (every stream, calibration logs) and one with the fewest streams.
WALKS = ["thesis-2015", "oxford-user1-hand"]


def kernel_name() -> str:
    """The kernel of this venv (its kernelspec directory lives under sys.prefix)."""
    from jupyter_client.kernelspec import KernelSpecManager

    specs = KernelSpecManager().get_all_specs()
    mine = [n for n, s in specs.items() if Path(s["resource_dir"]).resolve().is_relative_to(Path(sys.prefix).resolve())]
    assert mine, f"no Jupyter kernel installed in {sys.prefix}: {sorted(specs)}"
    return "python3" if "python3" in mine else mine[0]


def test_chapters_exist():
    assert CHAPTERS, "no chapter notebook in chapters/"


@pytest.mark.parametrize("chapter", CHAPTERS, ids=[c.stem for c in CHAPTERS])
def test_chapter_has_a_parameters_cell_with_walks_all(chapter):
    nb = nbformat.read(chapter, as_version=4)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code and "parameters" in code[0].metadata.get("tags", []), "first code cell must be tagged parameters"
    assert 'walks = "all"' in code[0].source


@pytest.mark.parametrize("walk", WALKS)
@pytest.mark.parametrize("chapter", CHAPTERS, ids=[c.stem for c in CHAPTERS])
def test_chapter_runs_on_one_walk(chapter, walk, tmp_path):
    import papermill as pm

    out = tmp_path / chapter.name
    pm.execute_notebook(str(chapter), str(out), parameters={"walks": walk}, kernel_name=kernel_name(),
                        cwd=str(tmp_path), progress_bar=False, log_output=False, execution_timeout=600)
    nb = nbformat.read(out, as_version=4)
    # papermill inserts the injected parameters right after the tagged cell.
    injected = [c for c in nb.cells if "injected-parameters" in c.metadata.get("tags", [])]
    assert len(injected) == 1
    assert walk in injected[0].source
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if o.get("output_type") == "error"]
    assert not errors

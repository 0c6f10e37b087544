"""The book's configuration is consistent before any build: the table of contents names files that
exist, and every citation key used in the chapters is in the bibliography (a missing one would fail
the `-W` build only after every notebook has executed)."""
import re
from pathlib import Path

import nbformat
import yaml

ROOT = Path(__file__).resolve().parents[1]
BIB = ROOT / "book" / "references.bib"
SUFFIXES = (".md", ".ipynb")


def _toc_files(node) -> list[str]:
    out = []
    if isinstance(node, dict):
        for k, v in node.items():
            if k in ("file", "root"):
                out.append(v)
            else:
                out += _toc_files(v)
    elif isinstance(node, list):
        for v in node:
            out += _toc_files(v)
    return out


def _bib_keys() -> list[str]:
    return re.findall(r"^@\w+\{([^,\s]+),", BIB.read_text(), flags=re.M)


def _sources() -> dict[Path, str]:
    texts = {}
    for p in [*ROOT.glob("chapters/*.ipynb"), *ROOT.glob("book/*.md")]:
        if p.suffix == ".ipynb":
            nb = nbformat.read(p, as_version=4)
            texts[p] = "\n".join(c.source for c in nb.cells if c.cell_type == "markdown")
        else:
            texts[p] = p.read_text()
    return texts


def test_every_toc_entry_exists():
    toc = yaml.safe_load((ROOT / "book" / "_toc.yml").read_text())
    files = _toc_files(toc)
    assert "book/intro" in files
    missing = [f for f in files if not any((ROOT / (f + s)).is_file() or (ROOT / f).is_file() for s in SUFFIXES)]
    assert not missing, f"book/_toc.yml names files that do not exist: {missing}"


def test_bibliography_keys_are_unique():
    keys = _bib_keys()
    assert keys and len(keys) == len(set(keys)), f"duplicate keys in {BIB.name}"


def test_every_cited_key_is_in_the_bibliography():
    known = set(_bib_keys())
    unknown = {}
    for p, text in _sources().items():
        for group in re.findall(r"\{cite(?::\w+)?\}`([^`]+)`", text):
            for key in (k.strip() for k in group.split(",")):
                if key not in known:
                    unknown.setdefault(str(p.relative_to(ROOT)), []).append(key)
    assert not unknown, f"citation keys missing from book/references.bib: {unknown}"


def test_run_py_rebuilds_every_page(monkeypatch, tmp_path):
    """`run.py book` re-executes every chapter: Sphinx re-reads only pages whose source changed,
    but the pages also depend on the package and the manifest (`walktraj add` then `run.py book`
    must show the new walk), so an incremental build would keep the previous numbers."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("run_py", ROOT / "run.py")
    run_py = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(run_py)
    calls = []
    monkeypatch.setattr(run_py, "run", lambda cmd, **kw: calls.append([str(c) for c in cmd]))
    html = tmp_path / "index.html"
    html.write_text("<html></html>")
    monkeypatch.setattr(run_py, "BOOK_HTML", html)
    run_py.build_book()
    (cmd,) = [c for c in calls if "build" in c]
    assert "--all" in cmd and {"-W", "-n", "--keep-going"} <= set(cmd)


def test_tables_are_not_captioned_as_figures():
    """The captioned {glue:figure} blocks are tables and the plots have no caption, so Sphinx's
    "Fig. N" numbers would number only the tables: numbering is off. sphinx-jupyterbook-latex forces
    numfig on at every build, so it must stay off too (the book builds HTML only)."""
    from jupyter_book.config import get_final_config

    config, _ = get_final_config(user_yaml=ROOT / "book" / "_config.yml", cli_config={"latex_individualpages": False},
                                 sourcedir=ROOT)
    assert config["numfig"] is False
    assert "sphinx_jupyterbook_latex" not in config["extensions"]

#!/usr/bin/env python3
"""Build the book or run the test suite, from a fresh clone, with one command.

    python3 run.py book   # -> _build/html/index.html
    python3 run.py test   # the whole test suite, notebooks included

Standard library only, so it runs on a machine that has nothing but Python >= 3.11.
Each step is printed before it runs; nothing else happens. The steps:

1. create the virtual environment ``.venv`` (stdlib ``venv``) if it does not exist;
2. install the exact pins of ``environment.txt`` and this package (editable) into it, unless a
   stamp file in ``.venv`` records that exactly these ``environment.txt`` + ``pyproject.toml``
   were already installed (so a re-run costs seconds, and a changed pin re-installs);
3. fetch the walks of ``data/walks.toml`` with ``walktraj fetch`` (checksums verified). Offline,
   point ``WALKTRAJ_DATA_MIRROR`` at a folder laid out like ``../shared/data``;
4. ``book``: build the Jupyter Book (every notebook executed; any Sphinx warning fails it);
   ``test``: run pytest on ``tests/`` and execute every notebook of ``chapters/`` with nbmake.

The exit status is non-zero as soon as a step fails.
"""
from __future__ import annotations

import argparse
import hashlib
import os
import shlex
import shutil
import subprocess
import sys
import time
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = ROOT / ".venv"
BIN = VENV / ("Scripts" if os.name == "nt" else "bin")
PY = BIN / "python"
# Records what was installed; lives inside .venv so deleting .venv also forgets it.
STAMP = VENV / "walktraj-install.sha256"
# The files whose content decides what must be installed.
INSTALL_INPUTS = ("environment.txt", "pyproject.toml")
BOOK_HTML = ROOT / "_build" / "html" / "index.html"
MIRROR_ENV = "WALKTRAJ_DATA_MIRROR"


class StepFailed(Exception):
    pass


def step(msg: str) -> None:
    print(f"\n==> {msg}", flush=True)


def run(cmd: list[str | Path], **kw) -> None:
    """Run one command in the repository root, echoing it; a non-zero exit stops run.py."""
    cmd = [str(c) for c in cmd]
    print("    $ " + " ".join(shlex.quote(c) for c in cmd), flush=True)
    rc = subprocess.call(cmd, cwd=ROOT, **kw)
    if rc != 0:
        raise StepFailed(f"`{' '.join(cmd)}` exited with status {rc}")


def install_digest() -> str:
    h = hashlib.sha256()
    for name in INSTALL_INPUTS:
        h.update(name.encode() + b"\0" + (ROOT / name).read_bytes() + b"\0")
    return h.hexdigest()


def setup_venv() -> None:
    step("1/3 virtual environment .venv")
    if PY.exists():
        print(f"    {VENV} exists")
    else:
        print(f"    creating {VENV} with {sys.executable}")
        # with_pip: the venv gets its own pip, so nothing is installed into the system Python.
        venv.EnvBuilder(with_pip=True).create(VENV)

    step("2/3 install the pinned dependencies and walktraj (editable)")
    digest = install_digest()
    if STAMP.exists() and STAMP.read_text().strip() == digest:
        print(f"    up to date: {STAMP.name} matches sha256 of {' + '.join(INSTALL_INPUTS)} ({digest[:12]})")
        return
    # One pip call, so the resolver sees the exact pins and the package's ranges together
    # and fails loudly if they disagree. Editable: edits to src/ are live without reinstalling.
    run([PY, "-m", "pip", "install", "--disable-pip-version-check", "-r", "environment.txt", "-e", "."])
    STAMP.write_text(digest + "\n")
    print(f"    recorded {digest[:12]} in {STAMP}")


def fetch_data() -> None:
    step("3/3 fetch the walks (data/walks.toml, sha256 checked)")
    mirror = os.environ.get(MIRROR_ENV)
    if mirror:
        # Made absolute for every later step: notebooks execute in chapters/, where a relative
        # ../shared/data (as the README writes it) would name another folder.
        mirror = str(Path(mirror).expanduser().resolve())
        os.environ[MIRROR_ENV] = mirror
        print(f"    reading the offline mirror {MIRROR_ENV}={mirror}")
    else:
        # Not used silently: which data a build reads is the user's decision, so only a hint.
        beside = ROOT.parent / "shared" / "data"
        print("    downloading into the cache (WALKTRAJ_CACHE, default the OS cache folder)")
        if beside.is_dir():
            print(f"    hint: {beside} exists; to build offline from it:  export {MIRROR_ENV}={beside}")
    run([BIN / "walktraj", "fetch"])


def build_book() -> None:
    step("build the book (Jupyter Book 1; notebooks executed; warnings are errors)")
    t0 = time.monotonic()
    # Built from the repository root so chapters/ and book/ are both in the source tree.
    # -W -n: any warning (broken reference, missing glue key, unknown citation) fails the build;
    # --keep-going: report all of them in one run instead of stopping at the first.
    # --all: Sphinx re-reads (and so re-executes) only pages whose source changed, but every page
    # also depends on the package, the manifest (a walk added with `walktraj add`) and the data;
    # without it a rebuild silently keeps the previous run's numbers.
    run([BIN / "jupyter-book", "build", ".", "--config", "book/_config.yml", "--toc", "book/_toc.yml",
         "-W", "-n", "--keep-going", "--all"])
    if not BOOK_HTML.is_file():
        raise StepFailed(f"the build reported success but {BOOK_HTML} does not exist")
    print(f"    built in {time.monotonic() - t0:.0f} s: {BOOK_HTML}")


def browser_setup() -> None:
    """Set-up for the browser test of the built book (tests/test_browser.py, Playwright).

    Playwright drives a browser that is already installed (CI: the Debian ``chromium`` package,
    installed by .ci/run); no browser is downloaded here. The test builds the book itself (with one
    extra walk added), or uses ``WALKTRAJ_BOOK_HTML`` when set, and fetches the maps' JavaScript
    with ``npm pack``. Anything further the browser test needs before pytest starts goes here.
    """
    found = shutil.which("chromium") or shutil.which("chromium-browser")
    step("browser for the browser tests")
    print(f"    {found}" if found else "    no chromium on PATH (Debian/Ubuntu: apt-get install chromium)")
    npm = shutil.which("npm")
    print(f"    npm: {npm}" if npm else "    no npm on PATH (Debian/Ubuntu: apt-get install npm)")


def run_tests() -> None:
    browser_setup()
    step("run the test suite: tests/ and every notebook of chapters/ (nbmake)")
    # python -m pytest: the venv's pytest, with the repository root on sys.path like a user.
    run([PY, "-m", "pytest", "tests", "--nbmake", "chapters"])


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("target", choices=["book", "test"],
                   help="book: build _build/html/index.html; test: run the whole test suite")
    args = p.parse_args(argv)
    if sys.version_info < (3, 11):
        print(f"run.py: Python >= 3.11 is needed (this is {sys.version.split()[0]})", file=sys.stderr)
        return 2
    t0 = time.monotonic()
    try:
        setup_venv()
        fetch_data()
        if args.target == "book":
            build_book()
        else:
            run_tests()
    except StepFailed as e:
        print(f"\nrun.py {args.target}: FAILED after {time.monotonic() - t0:.0f} s: {e}", file=sys.stderr)
        return 1
    print(f"\nrun.py {args.target}: done in {time.monotonic() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())

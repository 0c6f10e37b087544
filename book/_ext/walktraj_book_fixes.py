"""Two fixes for JavaScript errors every page of a Jupyter Book 1 build shows in a browser console.

* sphinx-thebe 0.3.1 adds its inline configuration script (``const THEBE_JS_URL = ...``) both to the
  application's and to the builder's script list under Sphinx 7.4, so every page declares the
  constant twice: "Identifier 'THEBE_JS_URL' has already been declared". Identical scripts are
  kept once per page.
* pydata-sphinx-theme 0.17's page template starts a first visit with ``localStorage.mode ||
  "{{ default_mode }}"``, a template variable nothing sets any more, so the mode is "", which the
  theme's script reports as "Got invalid theme mode" before falling back to "auto". The variable
  is set to "auto", the mode the theme falls back to anyway.

Found by ``tests/test_browser.py``; loaded through ``sphinx: local_extensions`` in ``book/_config.yml``.
It also adds one style sheet, ``static/walktraj.css`` (see that file).
"""
from pathlib import Path


def _page(app, pagename, templatename, context, doctree):
    if not context.get("default_mode"):
        context["default_mode"] = "auto"
    scripts = context.get("script_files")
    if not scripts:
        return
    seen = set()
    kept = []
    for js in scripts:
        # An inline script has filename None or "" depending on who added it.
        key = (getattr(js, "filename", None) or "", tuple(sorted((k, str(v)) for k, v in getattr(js, "attributes", {}).items())))
        if key in seen:
            continue
        seen.add(key)
        kept.append(js)
    context["script_files"] = kept


def _static(app, config):
    # static/walktraj.css: a wide table shown through {glue:figure} scrolls instead of running over
    # the page's right-hand column (a <figure> does not scroll the way a cell's output does).
    config.html_static_path.append(str(Path(__file__).parent / "static"))


def setup(app):
    app.connect("config-inited", _static)
    app.add_css_file("walktraj.css")
    # After other extensions have added their page scripts.
    app.connect("html-page-context", _page, priority=900)
    return {"parallel_read_safe": True, "parallel_write_safe": True}

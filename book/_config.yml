# Jupyter Book 1 configuration. Built from the repository root:
#   jupyter-book build . --config book/_config.yml --toc book/_toc.yml -W -n --keep-going
title: "Walking trajectories from smartphone sensors: a reproducible companion"
author: "The walktraj contributors, after Li Yang (2015)"
copyright: "2026"
only_build_toc_files: true
# Dot-folders hold caches (e.g. .cache/browser-assets with its own README.md files), never pages.
exclude_patterns: [".venv/*", "_build/*", "src/*", "tests/*", "data/*", "benchmarks/*", "out/*", "**.ipynb_checkpoints",
                   ".*/*", "**/node_modules/*"]

execute:
  execute_notebooks: force
  timeout: 600
  # A failing cell must fail the build (otherwise jupyter-book still exits 0).
  raise_on_error: true
  allow_errors: false

sphinx:
  # Fixes two console errors on every page (duplicate thebe script, empty theme mode); see the file.
  local_extensions:
    walktraj_book_fixes: _ext
  config:
    nb_execution_raise_on_error: true
    suppress_warnings: ["mystnb.unknown_mime_type"]
    bibtex_reference_style: author_year
    # No "Fig. N" numbers: Sphinx numbers only captioned figures, and the book's captioned ones are
    # tables ({glue:figure}), while its plots have no caption; the captions stay, unnumbered, and
    # carry the thesis' own numbers where they reproduce one (e.g. Table 4.4.1.1). See `latex:` below.
    numfig: false
    html_show_copyright: false

bibtex_bibfiles:
  - book/references.bib

# The book is built as HTML only. sphinx-jupyterbook-latex (for PDF builds) sets numfig to true on
# every build, whatever the builder, which would undo `numfig: false` above.
latex:
  use_jupyterbook_latex: false

parse:
  myst_enable_extensions:
    - dollarmath
    - amsmath

html:
  use_repository_button: false
  home_page_in_navbar: true

launch_buttons:
  notebook_interface: classic
  binderhub_url: ""
  thebe: false

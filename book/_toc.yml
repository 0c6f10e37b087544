# Table of contents. Paths are relative to the repository root (the book's source folder).
# Add chapters under `chapters:` in order; keep book/references last.
format: jb-book
root: book/intro
chapters:
- file: chapters/01_ingest
- file: chapters/02_filters_attitude
- file: chapters/03_magnetometer
- file: chapters/04_steps
- file: chapters/05_fusion
- file: chapters/06_accuracy
- file: book/gallery
- file: book/your_walk
- file: book/references

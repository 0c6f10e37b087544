# Table of contents. Paths are relative to the repository root (the book's source folder).
format: jb-book
root: book/intro
chapters:
- file: chapters/01_ingest

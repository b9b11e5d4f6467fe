# Table of contents (Jupyter Book 1.x, sphinx-external-toc).
format: jb-book
root: book/intro
chapters:
  - file: book/method
  - file: book/status

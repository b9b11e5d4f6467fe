# Jupyter Book 1.x configuration (jupyter-book==1.0.4.post1; not 2.x/mystmd).
# Built from the repository root: `make book`.
title: "BCDA reproduced: Broad Critic Deep Actor RL, checked"
author: bcda-book developers
copyright: "2026"

only_build_toc_files: true
exclude_patterns:
  - .venv
  - .venv/**
  - _build
  - _build/**
  - data
  - data/**
  - tests
  - tests/**
  - README.md
  - runs
  - runs/**
  - bcda
  - bcda/**
  - "**/.ipynb_checkpoints"
  - .pytest_cache
  - "**/.pytest_cache/**"
  - notebooks/*.py

execute:
  # Notebooks are committed executed; the book renders their outputs as they are.
  execute_notebooks: "off"
  raise_on_error: true

parse:
  myst_enable_extensions:
    - dollarmath
    - amsmath

repository:
  url: https://github.com/bcda-book/bcda-book  # the repository button's target: set it where the book is published
  branch: main

html:
  use_repository_button: true
  use_issues_button: false
  use_edit_page_button: false

sphinx:
  # MathJax from a package, not a CDN: the built book reads offline.
  extra_extensions:
    - sphinx-mathjax-offline
  local_extensions:
    bcda_book: book/_ext  # plotly.js served offline to the interactive figures
  config:
    html_static_path: [book/_static]
    html_css_files: [bcda.css]
    html_js_files: [bcda.js]
    nb_code_prompt_show: "Show code"
    nb_code_prompt_hide: "Hide code"
    nb_render_markdown_format: myst  # markdown outputs get MyST, dollar maths included

launch_buttons:
  notebook_interface: classic
  binderhub_url: ""
  jupyterhub_url: ""
  colab_url: ""
  thebe: false

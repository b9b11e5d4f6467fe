# bcda-book: `make book` builds the book, `make test` runs the tests.
# Both create .venv on first use (python3 from PATH).

PYTHON ?= python3
VENV := .venv
PYTEST_ARGS ?=

.PHONY: venv test test-fast book clean

$(VENV)/.installed: environment.txt pyproject.toml
	test -x $(VENV)/bin/python || $(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install -r environment.txt
	$(VENV)/bin/pip install --no-deps -e .
	touch $@

venv: $(VENV)/.installed

test: $(VENV)/.installed
	$(VENV)/bin/python -m pytest -n 2 --dist load -q $(PYTEST_ARGS) tests

test-fast: $(VENV)/.installed
	$(VENV)/bin/python -m pytest -n 2 --dist load -q -m "not slow" $(PYTEST_ARGS) tests

book: $(VENV)/.installed
	$(VENV)/bin/python -m bcda verify
	$(VENV)/bin/jupyter-book build . --all -W --keep-going
	@echo "Book built: $(CURDIR)/_build/html/index.html"

clean:
	rm -rf _build

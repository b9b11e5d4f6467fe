# bcda-book: `make book` builds the book, `make test` runs the tests.
# Both create .venv on first use (python3 from PATH).

PYTHON ?= python3
VENV := .venv
PYTEST_ARGS ?=

.PHONY: venv browser test test-fast test-long nbval notebooks book clean

$(VENV)/.installed: environment.txt pyproject.toml
	test -x $(VENV)/bin/python || $(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install -r environment.txt
	$(VENV)/bin/pip install --no-deps -e .
	touch $@

venv: $(VENV)/.installed

# The book's browser check needs Debian's chromium and chromium-driver: installed here when
# missing (as root, or through sudo), so that `make test` runs it on a fresh machine too.
browser:
	@if [ ! -x /usr/bin/chromium ] || [ ! -x /usr/bin/chromedriver ]; then \
	    echo "installing Debian's chromium and chromium-driver for the browser check"; \
	    SUDO=$$( [ "$$(id -u)" = 0 ] || echo sudo ); \
	    $$SUDO apt-get update -qq && \
	    DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq chromium chromium-driver; \
	fi

# CI's command. Slow tests are scheduled first (tests/conftest.py) and the book's tests share
# one worker, which builds the book once; --durations prints what the time went on.
test: $(VENV)/.installed browser
	$(VENV)/bin/python -m pytest -n 2 --dist loadgroup -q -m "not long" --durations=15 \
		$(PYTEST_ARGS) tests
	$(MAKE) nbval

# Execute every committed notebook against committed data: cells tagged
# nbval-check-output (tables, glued numbers) must reproduce their stored output exactly;
# the others must run without error.
nbval: $(VENV)/.installed
	$(VENV)/bin/python -m pytest -n 2 --dist loadfile -q --nbval-lax --nbval-current-env \
		--nbval-sanitize-with notebooks/nbval_sanitize.cfg \
		-p no:cacheprovider notebooks/*.ipynb

test-fast: $(VENV)/.installed
	$(VENV)/bin/python -m pytest -n 2 --dist load -q -m "not slow and not long" $(PYTEST_ARGS) tests

# The learning criteria on more seeds and on the reference path (tests/test_learning.py).
test-long: $(VENV)/.installed
	$(VENV)/bin/python -m pytest -n 2 --dist load -q -m long --durations=15 $(PYTEST_ARGS) tests

# Re-execute every notebook in place against data/ (after new results), tag its cells for the
# book (scripts/tag_cells.py: code hidden, parameter cells removed), keep the py pairs in
# sync. Commit the notebooks together with the data they were executed on.
notebooks: $(VENV)/.installed
	$(VENV)/bin/jupytext --sync notebooks/*.ipynb
	for f in notebooks/*.ipynb; do $(VENV)/bin/jupyter execute --inplace $$f || exit 1; done
	$(VENV)/bin/python scripts/tag_cells.py
	$(VENV)/bin/jupytext --sync notebooks/*.ipynb

book: $(VENV)/.installed
	$(VENV)/bin/python -m bcda verify
	$(VENV)/bin/jupyter-book build . --all -W --keep-going
	@echo "Book built: $(CURDIR)/_build/html/index.html"

clean:
	rm -rf _build

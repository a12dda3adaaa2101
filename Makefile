# iasmon — two commands do all set-up on a fresh machine with only Python and make.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-$(shell cat pyproject.toml | sha1sum | cut -c1-12)

.PHONY: serve test lint install venv clean bench validation browser screenshots

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet -e '.[test]'
	# the numba kernels compiled ahead of time (aotkernels): the simulator's (integrator, sensor
	# synthesis; simulator/_aot.py) and the diagnostics' (the adaptive and the fixed-level trigger, the
	# ramp fit and edge count, the IAS spline and FIR filters, the mains check, the hole pattern, built
	# for this CPU; diagnostics/_aot.py); ~1 min, else on first use
	$(BIN)/python -c "from simulator import _aot; _aot.build_all()"
	$(BIN)/python -c "from diagnostics import _aot; _aot.build_all()"
	rm -f $(VENV)/.installed-*
	touch $(STAMP)

install: $(STAMP)

# Main job: the REST service on 127.0.0.1:8000 with the embedded SQLite store in the user's data
# directory (~/.local/share/iasmon); `make serve PORT=8080 HOST=0.0.0.0` (or IASMON_PORT/IASMON_HOST).
HOST ?=
PORT ?=
serve: install
	$(BIN)/iasmon serve $(if $(HOST),--host $(HOST)) $(if $(PORT),--port $(PORT))

# Debian's chromium for the browser tests (tests/browser.py: offline /docs, the /ui pages, the report file;
# Playwright drives it, its own browser download is never used); they skip without it outside CI.
browser:
	@if [ -x /usr/bin/chromium ]; then echo "chromium: /usr/bin/chromium"; \
	else apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium; fi

# Coverage of the three packages (with the doctests); the run fails below COV_MIN %
# (measured 90.8 % on 2026-12-15 with every issue-10..14 branch merged; job functions run in
# spawned workers, which are not traced).
COV_MIN ?= 90
COV    := --cov=plaindata --cov=aotkernels --cov=simulator --cov=diagnostics --cov=service --cov-report=term:skip-covered --cov-fail-under=$(COV_MIN)

test: install
	$(BIN)/python -m ruff check .
	$(BIN)/python -m mypy
	$(BIN)/lint-imports
	$(BIN)/python -m pytest -n 2 -q $(COV)

# The README's screenshots refreshed from the browser tests (make test writes them to build/screenshots/).
screenshots: install browser
	IASMON_SCREENSHOTS_DIR=$(CURDIR)/docs/screenshots $(BIN)/python -m pytest -q -p no:cacheprovider \
		tests/service/ui/test_browser.py tests/service/ui/test_browser_explained.py tests/service/ui/test_browser_setup.py

lint: install
	$(BIN)/python -m ruff check .
	$(BIN)/python -m mypy
	$(BIN)/lint-imports

validation: install
	$(BIN)/python -m pip install --quiet -e '.[plots]'
	$(BIN)/python scripts/make_validation.py

bench: install
	for b in benchmarks/bench_*.py; do $(BIN)/python $$b; done

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache

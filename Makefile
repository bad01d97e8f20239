# The two commands: `make run` serves on http://127.0.0.1:8000, `make test` runs the suite.
# Both create .venv on first use and install the project into it: pyproject.toml says what
# it needs (in ranges), requirements.lock the exact versions installed here and in CI.
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
LOCK := requirements.lock
PIP := $(BIN)/python -m pip install --quiet -c $(LOCK)
RUN_STAMP := $(VENV)/.installed-run
STAMP := $(VENV)/.installed-dev

.PHONY: run test install lint clean browser ocr postgres lock docs

$(BIN)/python:
	$(PYTHON) -m venv $(VENV) || python3 -m venv $(VENV)

# `make run`: the service and its PostgreSQL driver, no development tools.
$(RUN_STAMP): $(BIN)/python pyproject.toml $(LOCK)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(PIP) -e ".[postgres]"
	touch $(RUN_STAMP)

# `make test`: everything, with the test, lint, benchmark and docs tools.
$(STAMP): $(RUN_STAMP)
	$(PIP) -e ".[dev]"
	touch $(STAMP)

install: $(STAMP) ocr

run: $(RUN_STAMP)
	$(BIN)/actflex serve

# Write requirements.lock anew from what .venv holds (after changing pyproject.toml).
lock: $(STAMP)
	$(BIN)/python -m pip freeze --exclude-editable | grep -iv '^actflex' > $(LOCK)

# The browser tests drive Debian's chromium through Playwright (which must not download a
# browser of its own); install it when it is missing, as root or through sudo.
CHROMIUM := /usr/bin/chromium
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)

browser:
	@[ -x $(CHROMIUM) ] || { $(SUDO) apt-get update -qq && \
		DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq chromium >/dev/null; }

# The drawing decoder reads parts lists and labels with Debian's tesseract-ocr (optional at run
# time: without it parts are named from shape, place and the task); the tests need it.
TESSERACT := /usr/bin/tesseract

ocr:
	@[ -x $(TESSERACT) ] || { $(SUDO) apt-get update -qq && \
		DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq tesseract-ocr >/dev/null; }

# The store's tests also run on PostgreSQL: the suite starts a throw-away cluster of its own
# with Debian's server programs (initdb, pg_ctl), installed here when they are missing.
postgres:
	@ls /usr/lib/postgresql/*/bin/initdb >/dev/null 2>&1 || command -v initdb >/dev/null || { \
		$(SUDO) apt-get update -qq && \
		DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq postgresql >/dev/null; }

# Two processes (pytest-xdist), each test file kept on one: most tests wait on servers and
# jobs, so two cores run the suite in about half the time. TEST_WORKERS=0 runs it in one.
# The 25 slowest tests are listed at the end, to show where the suite's time goes.
TEST_WORKERS ?= 2

test: $(STAMP) browser ocr postgres
	ACTFLEX_REQUIRE_BROWSER=1 ACTFLEX_REQUIRE_OCR=1 ACTFLEX_REQUIRE_POSTGRES=1 \
		$(BIN)/python -m pytest -n $(TEST_WORKERS) --dist loadfile --durations=25

lint: $(STAMP)
	$(BIN)/ruff check .

# The documentation site (mkdocs.yml, docs/) into site/; --strict fails on a broken link.
docs: $(STAMP)
	$(BIN)/mkdocs build --strict --site-dir site

clean:
	rm -rf $(VENV) *.egg-info build dist actflex.db actflex.db-wal actflex.db-shm

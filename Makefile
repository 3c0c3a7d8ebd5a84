# `make demo` runs the pipeline on the bundled study; `make test` runs the suite; `make docs`
# builds the API reference into build/docs/. All three create .venv with Python >= 3.12 and
# (re)install the package when pyproject.toml or constraints.txt (the tested versions)
# change; `make lock` refreshes constraints.txt.
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

PYTHON312 := $(shell for c in python3.12 python3 $$HOME/.pyenv/versions/3.12*/bin/python3.12 /usr/bin/python3.12 /usr/local/bin/python3.12; do \
	if $$c -c 'import sys; sys.exit(0 if sys.version_info >= (3, 12) else 1)' >/dev/null 2>&1; then echo $$c; break; fi; done)

.PHONY: test demo docs bench lint lock clean

# the study app's browser tests drive Debian's chromium (Playwright cannot download a browser
# here); apt installs it where it is missing (CI runs as root on a fresh machine)
CHROMIUM := /usr/bin/chromium

$(PY):
	@if [ -z "$(PYTHON312)" ]; then echo "error: teachermodel needs Python >= 3.12 (python3.12 not found)" >&2; exit 2; fi
	$(PYTHON312) -m venv $(VENV)

$(STAMP): pyproject.toml constraints.txt | $(PY)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -c constraints.txt -e '.[dev]'
	@touch $(STAMP)

$(CHROMIUM):
	@command -v apt-get >/dev/null || { echo "error: the app tests need chromium at $(CHROMIUM) (apt-get not found)" >&2; exit 2; }
	apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium

test: $(STAMP) $(CHROMIUM)
	$(PY) -m pytest -q -n 2 --dist loadfile --durations=25

demo: $(STAMP)
	$(VENV)/bin/teachermodel demo

# the API reference from the docstrings (mkdocs.yml), strict: a warning fails the build
docs: $(STAMP)
	$(VENV)/bin/mkdocs build --strict
	@echo "API reference: build/docs/index.html"

bench: $(STAMP)
	$(PY) benchmarks/run_all.py

lint: $(STAMP)
	$(VENV)/bin/ruff check teachermodel tests benchmarks docs
	$(VENV)/bin/ruff format --check teachermodel tests benchmarks docs

# resolve the newest versions pyproject.toml allows into constraints.txt (then run make test)
lock: | $(PY)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) .ci/lock.py

clean:
	rm -rf $(VENV) .pytest_cache

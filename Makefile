# Both targets bootstrap the virtual environment from pyproject.toml on a fresh machine.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: run test test-slow test-scalar lint docs bench reproduce clean

# Python then caches the bytecode of what it imports (in the venv and the checkout): with
# PYTHONDONTWRITEBYTECODE=1, as on these machines, and an install without byte-compiling,
# every process (the service, each Dask worker, each test worker) compiled pandas, distributed
# and the rest from source again: `import service.app` 8.8 s against 3.1 s (docs/performance.md)
unexport PYTHONDONTWRITEBYTECODE

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q uv  # uv's resolver and installer: 12 s for the 47 s of pip's (docs/performance.md)
	$(VENV)/bin/uv pip install -q --python $(PY) -e ".[service,test,lint,docs]"  # the core alone: pip install .
	touch $(STAMP)

run: $(STAMP)
	$(PY) -m service

# one pytest-xdist worker per core; each test module stays on one worker (its service starts once)
TEST_WORKERS ?= 2

test: $(STAMP)
	$(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadscope

test-slow: $(STAMP)
	$(PY) -m pytest -q -m slow

test-scalar: $(STAMP)  # the physics tests again, every evaluate on the scalar reference kernel
	PGT_KERNEL=scalar $(PY) -m pytest -q tests/physics

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/mypy

# the documentation site into site/ (open site/index.html); offline, and --strict: a broken
# link or reference is an error (tests/ops/test_docs.py builds it the same way)
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict --site-dir site

reproduce: $(STAMP)
	$(PY) -m paper --quick

bench: $(STAMP)
	$(PY) bench/kernel.py

clean:
	rm -rf $(VENV) .pytest_cache site

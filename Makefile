# `make demo` and `make test` each build .venv on first use, from the committed lock.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
LOCK := requirements.lock
LOCKED := $(VENV)/.locked
STAMP := $(VENV)/.installed

.PHONY: demo test check-lock lint bench lock clean

# The environment: exactly the lock's versions, every file checked against its hash. A new
# lock builds it anew.
$(LOCKED): $(LOCK)
	rm -rf $(VENV)
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --require-hashes -r $(LOCK)
	touch $(LOCKED)

# Then lagless itself, with no dependency resolved and the locked build backend (no
# isolated build environment, which would fetch the newest setuptools).
$(STAMP): $(LOCKED) pyproject.toml
	$(BIN)/python -m pip install --quiet --no-deps --no-build-isolation -e .
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/lagless demo --out runs/demo

check-lock: $(STAMP)
	$(BIN)/python tools/lock.py --check

lint: $(STAMP)
	$(BIN)/ruff check src tests tools
	$(BIN)/mypy src tools

test: check-lock lint
	$(BIN)/pytest -q

bench: $(STAMP)
	$(BIN)/lagless bench

# Resolve the lock anew from pyproject.toml (uv pip compile); UPGRADE=1 takes every
# package to its newest allowed version. Run `make test` after it.
lock: $(STAMP)
	$(BIN)/python tools/lock.py $(if $(UPGRADE),--upgrade)

clean:
	rm -rf $(VENV) runs .pytest_cache .mypy_cache .ruff_cache

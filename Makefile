# One command per check; each sets up its own environment from nothing.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
# The exact versions to install (a pip constraints file); `make LOCK= test` installs from
# pyproject.toml's ranges alone. PIP_CONSTRAINT also pins the build backend's environment.
LOCK ?= constraints.txt
LOCK_ENV := $(if $(LOCK),PIP_CONSTRAINT=$(abspath $(LOCK)),PIP_CONSTRAINT=)
STAMP := $(VENV)/.installed-$(if $(LOCK),$(notdir $(LOCK)),ranges)
# pytest processes (pytest-xdist): the suite's modules are independent, and the machine
# has 2 cores; `make TEST_WORKERS=0 test` runs it in one process.
TEST_WORKERS ?= 2

.PHONY: test test-oldest lint bench fuzz lock reproduce-paper clean

$(STAMP): pyproject.toml $(LOCK)
	$(PYTHON) -m venv $(VENV)
	rm -f $(VENV)/.installed-*
	$(LOCK_ENV) $(PY) -m pip install --quiet --upgrade pip
	$(LOCK_ENV) $(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

test: $(STAMP)
	$(PY) -m ruff check motionuq tests benchmarks docs
	$(VENV)/bin/lint-imports
	MOTIONUQ_LOCK='$(LOCK)' OPENBLAS_NUM_THREADS=1 $(PY) -m pytest -q -n $(TEST_WORKERS)

lint: $(STAMP)
	$(PY) -m ruff check motionuq tests benchmarks docs
	$(VENV)/bin/lint-imports

# The suite on the oldest versions pyproject.toml admits (constraints-oldest.txt), in a
# venv of its own; the README states its last result.
test-oldest:
	$(MAKE) --no-print-directory VENV=.venv-oldest LOCK=constraints-oldest.txt test

# Write the lock from what the venv has now (after `make LOCK= test` on newer releases);
# the build backend's pin (setuptools, never in the venv) is kept from the old lock.
lock: $(STAMP)
	{ grep -E '^(#|setuptools==)' constraints.txt; \
	  $(PY) -m pip freeze --all --exclude-editable | grep -vE '^(motionuq|setuptools)=='; \
	} > constraints.new && mv constraints.new constraints.txt

fuzz: $(STAMP)
	MOTIONUQ_FUZZ=1 $(PY) -m pytest -q tests/test_spec_property.py

bench: $(STAMP)
	OPENBLAS_NUM_THREADS=1 $(PY) -m benchmarks.run

reproduce-paper:
	@start=$$(date +%s); $(MAKE) --no-print-directory $(STAMP); end=$$(date +%s); \
	OPENBLAS_NUM_THREADS=1 $(PY) -m motionuq.commands.reproduce --out results/paper --lock '$(LOCK)' --setup-seconds $$((end - start))

clean:
	rm -rf $(VENV) .venv-oldest build *.egg-info

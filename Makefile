# One command per check; each sets up its own environment from nothing.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: test lint bench fuzz reproduce-paper clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

test: $(STAMP)
	$(PY) -m ruff check motionuq tests benchmarks
	$(VENV)/bin/lint-imports
	OPENBLAS_NUM_THREADS=1 $(PY) -m pytest -q

lint: $(STAMP)
	$(PY) -m ruff check motionuq tests benchmarks
	$(VENV)/bin/lint-imports

fuzz: $(STAMP)
	MOTIONUQ_FUZZ=1 $(PY) -m pytest -q tests/test_spec_property.py

bench: $(STAMP)
	OPENBLAS_NUM_THREADS=1 $(PY) -m benchmarks.run

reproduce-paper:
	@start=$$(date +%s); $(MAKE) --no-print-directory $(STAMP); end=$$(date +%s); \
	OPENBLAS_NUM_THREADS=1 $(PY) -m motionuq.commands.reproduce --out results/paper --setup-seconds $$((end - start))

clean:
	rm -rf $(VENV) build *.egg-info

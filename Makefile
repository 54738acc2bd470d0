# One command to set up and run the demo, one to set up and run the tests.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test lint typecheck clean

$(STAMP): pyproject.toml setup.py constraints-ci.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -c constraints-ci.txt -e ".[analysis,rl,zoo,opt,render,dev,distributed,docs,jax,imitation]"
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/mt-gym demo --overwrite  # the scratch folder mt_gym-results/demo

test: $(STAMP)
	$(PY) -m pytest -n 2 -q
	$(PY) tests/dispatch_levels.py -n 2
	$(VENV)/bin/ruff check mt_gym baselines tests
	$(MAKE) typecheck
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict --quiet --site-dir "$$(mktemp -d)"
	PYTHON=$(abspath $(PY)) tests/packaging/check_wheel.sh
	PYTHON=$(abspath $(PY)) tests/packaging/check_gymnax.sh

lint: $(STAMP)
	$(VENV)/bin/ruff check mt_gym baselines tests
	$(MAKE) typecheck

# mypy, configured in pyproject.toml ([tool.mypy]: files, strictness, third-party overrides)
typecheck: $(STAMP)
	$(VENV)/bin/mypy

clean:
	rm -rf $(VENV) mt_gym-results/demo .pytest_cache .mypy_cache site

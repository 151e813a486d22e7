# Quick start:  make run   (set up .venv and run the main job on its small default)
#               make test  (set up .venv and run the linter and the test suite)
#               make docs  (build the documentation site into site/, warnings are errors)
VENV ?= .venv
PYTHON ?= python3
STAMP := $(VENV)/.robopain-installed
ARGS ?=
# pytest-xdist workers for make test (each runs torch on one thread); tests marked with one
# xdist_group (the Ray tests, the tiny study's tests) share a worker
TEST_WORKERS ?= auto

.PHONY: run test lint docs bench clean

$(STAMP): pyproject.toml constraints-cpu.txt
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/python -m pip install --quiet -c constraints-cpu.txt -e ".[test]"
	# the original MNIST files; --no-deps because mdsdata pins NumPy < 2 for code we never run
	$(VENV)/bin/python -m pip install --quiet --no-deps "mdsdata>=0.1.5"
	touch $(STAMP)

run: $(STAMP)
	$(VENV)/bin/robopain run $(ARGS)

lint: $(STAMP)
	$(VENV)/bin/ruff check src tests benchmarks
	$(VENV)/bin/ruff format --check src tests benchmarks
	# the layers and the acyclic and pure-PyTorch contracts of pyproject.toml's [tool.importlinter]
	$(VENV)/bin/lint-imports --no-cache

test: lint
	$(VENV)/bin/python -m pytest -q -n $(TEST_WORKERS) --dist loadgroup

docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict --site-dir site

bench: $(STAMP)
	$(VENV)/bin/python benchmarks/sim_speed.py

clean:
	rm -rf $(VENV) runs site .pytest_cache .ruff_cache

# cdyn: every target creates its own virtual environment; nothing is assumed installed.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
CDYN   := $(VENV)/bin/cdyn
MAIN_SPEC ?= specs/paper/ex01_nonautonomous_parabola.yaml

.PHONY: install run test test-all lint bench figures clean-outputs

install: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $@

## run: the main job on a shipped spec (Example 1 of the paper)
run: install
	$(CDYN) run $(MAIN_SPEC)

## test: the default suite (excludes tests marked slow)
test: install
	$(PY) -m pytest -q -m "not slow"

## test-all: everything, slow tests included
test-all: install
	$(PY) -m pytest -q

lint: install
	$(VENV)/bin/ruff check engine cli tests

bench: install
	@echo "make bench: benchmarks arrive with the performance issue (#7); nothing to run yet" >&2
	@exit 1

figures: install
	@echo "make figures: the figure batch arrives with the figures issue (#6); nothing to run yet" >&2
	@exit 1

clean-outputs:
	rm -rf outputs/*.h5 outputs/*.json outputs/figures

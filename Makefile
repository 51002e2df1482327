# Umbra: the two Quick-start commands are `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.umbra-installed

.PHONY: demo test scenes extension bench clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

scenes: $(STAMP)
	$(PY) -m pipeline scenes --if-missing

demo: scenes
	$(PY) -m pipeline compare sphere_on_plane --out out/demo

test: scenes
	$(PY) -m pytest -q

extension: $(STAMP)
	$(PY) -m pipeline extension --out dist

bench: scenes
	$(PY) -m pipeline bench

clean:
	rm -rf out dist build *.egg-info

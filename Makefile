# Umbra: the two Quick-start commands are `make demo` and `make test`.
PYTHON ?= python3
# The Blender release (PyPI bpy) to run on.  The default lives in .venv; any other, such
# as `make test BPY=4.5.17`, gets its own venv (.venv-bpy-4.5.17) and its own built-in
# scenes (blend_scenes/<release>/), so switching releases rebuilds nothing twice and
# mixes nothing.  Tested releases: docs/blender-versions.md.
DEFAULT_BPY := 5.0.1
BPY ?= $(DEFAULT_BPY)
ifeq ($(BPY),$(DEFAULT_BPY))
VENV := .venv
else
VENV := .venv-bpy-$(BPY)
endif
PY := $(VENV)/bin/python
STAMP := $(VENV)/.umbra-installed

.PHONY: demo test scenes extension bench clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]' 'bpy==$(BPY)'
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
	rm -rf out dist build *.egg-info blend_scenes/*/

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

.PHONY: demo test scenes extension bench clean clients

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]' 'bpy==$(BPY)'
	touch $(STAMP)

scenes: $(STAMP)
	$(PY) -m pipeline scenes --if-missing

demo: scenes
	$(PY) -m pipeline compare sphere_on_plane --out out/demo

test: scenes clients
	$(PY) -m pytest -q

# The real clients the glTF export is checked by and viewed with (clients/package.json,
# pinned in its package-lock.json): npm ci, then three.js bundled for viewer.html.
# Without node/npm this says so and goes on: the tests that need them skip.
CLIENTS_STAMP := clients/node_modules/.umbra-installed
clients: $(CLIENTS_STAMP)
$(CLIENTS_STAMP): clients/package.json clients/package-lock.json clients/viewer.js
	@if command -v npm >/dev/null 2>&1; then \
		cd clients && npm ci --no-audit --no-fund --loglevel=error && npm run --silent bundle && touch node_modules/.umbra-installed; \
	else echo "clients: npm not found; the glTF client tests will skip (CI installs node)"; fi

extension: $(STAMP)
	$(PY) -m pipeline extension --out dist

bench: scenes
	$(PY) -m pipeline bench

clean:
	rm -rf out dist build *.egg-info blend_scenes/*/

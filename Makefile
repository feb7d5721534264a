# Every target sets itself up (system packages, venv, pip) and is safe to run again.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
REAL ?= $(abspath ../shared/real)
BACKGROUNDS ?=
TEST_WORKERS ?= auto   # pytest-xdist processes (auto: one per core; 0 runs the tests in this process)
OUT ?= $(if $(BACKGROUNDS),out/demo-$(notdir $(abspath $(BACKGROUNDS))),out/demo)
export REART_REAL_DATA ?= $(if $(wildcard $(REAL)),$(REAL),)

.PHONY: setup demo test bench bench-blender-env lint clean

setup: $(STAMP)

$(STAMP): pyproject.toml scripts/install-system-deps.sh
	bash scripts/install-system-deps.sh
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[dev,ray,model]'
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/samert demo --out $(OUT) $(if $(BACKGROUNDS),--backgrounds $(BACKGROUNDS))

test: $(STAMP)
	$(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadgroup --durations=25 $(PYTEST_ARGS)

bench: $(STAMP)
	$(PY) bench/render.py --platforms egl,osmesa
	$(PY) bench/sample.py
	$(PY) bench/generate.py

# Optional: bench/generate.py's Cycles comparison runs bpy 5.0.1 (Python 3.11, numpy<2) from its own
# environment, .venv-blender/ (~400 MB download, ~1 GB); not part of setup, test, demo or CI.
bench-blender-env:
	bash scripts/blender-env.sh .venv-blender

lint: $(STAMP)
	$(VENV)/bin/ruff check .

clean:
	rm -rf $(VENV) out

# The only commands a new user needs:  make results   and   make test
# Everything is installed from PyPI into .venv (created on first use, refreshed when
# pyproject.toml changes).

SHELL   := /bin/bash
PYTHON  ?= $(shell command -v python3.11 2>/dev/null || command -v python3)
VENV    := .venv
PY      := $(VENV)/bin/python
STAMP   := $(VENV)/.installed

# Headless rendering for MuJoCo / dm_control (EGL, from Mesa). osmesa works only where libOSMesa
# is installed: with MUJOCO_GL=osmesa and no library, `import mujoco` itself fails.
MUJOCO_GL ?= egl
export MUJOCO_GL

.PHONY: results test test-slow bench mjcf env FORCE

results: $(STAMP)
	$(PY) -m comparisons --out results
	$(PY) scripts/line_hold_controller.py --out results/line_hold_controller.md
	$(PY) scripts/bench_step.py --out results/bench_step.md

# The default selection on TEST_WORKERS processes (pytest-xdist); the tests that read the main
# job's session run share one worker (tests/conftest.py), so it runs once.
TEST_WORKERS ?= 2

test: $(STAMP)
	$(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadgroup
	$(VENV)/bin/ruff check .

# The tests marked slow (outside `make test`). pytest exits 5 when none is selected; that is not
# a failure here.
test-slow: $(STAMP)
	$(PY) -m pytest -q -m slow -n $(TEST_WORKERS) --dist loadgroup || [ $$? -eq 5 ]

# Benchmarks (not part of the tests): the fluid plugin's cost against bare MuJoCo.
bench: $(STAMP)
	$(PY) scripts/bench_step.py --out results/bench_step.md
	$(PY) scripts/bench_scale.py --out results/bench_scale.md
	$(PY) scripts/profile_compute.py --out results/profile_compute.md

mjcf: $(STAMP)
	$(PY) scripts/generate_mjcf.py

env: $(STAMP)

# (Re)install when pyproject.toml is newer than the stamp, or when .venv/bin/python is missing;
# the venv itself is only created when its interpreter is missing.
$(STAMP): pyproject.toml $(if $(wildcard $(PY)),,FORCE)
	@if [ ! -x $(PY) ]; then \
	  test -n "$(PYTHON)" || { echo "error: neither python3.11 nor python3 found" >&2; exit 1; }; \
	  echo "$(PYTHON) -m venv $(VENV)"; \
	  $(PYTHON) -m venv $(VENV); \
	fi
	$(PY) -m pip install -e '.[test,cluster]'
	touch $@

FORCE:

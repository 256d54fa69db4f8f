# Two entry points (see README): `make report` and `make test`. Both create the virtual
# environment from environment.txt when it is missing or older than environment.txt.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
# The install: pip puts uv (pinned) into the new venv and uv installs environment.txt from PyPI
# (several times faster than pip: the wheels are fetched and unpacked in parallel); should uv
# fail, for any reason, pip installs the same pins. PIP_INDEX_URL / PIP_EXTRA_INDEX_URL, when
# set, are handed to uv too, so both read the same index.
UV_VERSION := 0.13.8
UV := $(VENV)/bin/uv
UV_INDEX := $(if $(PIP_INDEX_URL),--index-url $(PIP_INDEX_URL))$(if $(PIP_EXTRA_INDEX_URL), --extra-index-url $(PIP_EXTRA_INDEX_URL))
# Tests: TEST_JOBS pytest-xdist workers (`make test TEST_JOBS=1` for one process); conftest.py
# plans the work units so that no shared fixture is built twice and the long items start first.
TEST_JOBS ?= 2
TEST_FLAGS := $(if $(filter-out 1,$(TEST_JOBS)),-n $(TEST_JOBS) --dist loadgroup)
# Single-threaded BLAS: the matrices here are small (faster on 2 cores), and results do not
# depend on how many threads a process happens to get.
export OPENBLAS_NUM_THREADS := 1
export OMP_NUM_THREADS := 1
export MKL_NUM_THREADS := 1

# Report builds: JOBS notebooks at a time; unchanged notebooks come from report/.cache unless
# FRESH=1 (`make report FRESH=1` executes every notebook again). A cache entry is used only
# after its files' SHA-256 check; Ctrl-C stops a build within seconds (kernels killed, nothing
# half-written, the previous report kept, exit status 130).
JOBS ?= 2
BUILD_FLAGS := --jobs $(JOBS)$(if $(FRESH), --fresh)

.PHONY: report test quick-report bench clean venv

venv: $(STAMP)

$(STAMP): environment.txt pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	@if $(PY) -m pip install --quiet uv==$(UV_VERSION) \
	    && $(UV) pip install --quiet --python $(PY) $(UV_INDEX) -r environment.txt \
	    && $(UV) pip install --quiet --python $(PY) --no-deps -e .; then \
	  echo "installed environment.txt into $(VENV) with uv $(UV_VERSION)"; \
	else \
	  echo "uv did not install environment.txt: installing it with pip"; \
	  $(PY) -m pip install --quiet --upgrade pip \
	    && $(PY) -m pip install --quiet -r environment.txt \
	    && $(PY) -m pip install --quiet --no-deps -e .; \
	fi
	@touch $(STAMP)

## Execute the notebooks that changed (all with FRESH=1) and build report/build/index.html
report: $(STAMP)
	$(PY) report/build.py $(BUILD_FLAGS)

## Same with small Monte Carlo counts (what the tests use)
quick-report: $(STAMP)
	$(PY) report/build.py --quick $(BUILD_FLAGS)

## Whole test suite: unit tests, every notebook through nbmake, the report (quick, cached) in a browser
test: $(STAMP)
	$(PY) -m pytest $(TEST_FLAGS)

## Benchmarks (print ratios; not part of the tests)
bench: $(STAMP)
	@for script in benchmarks/bench_*.py; do echo "== $$script"; $(PY) $$script || exit 1; done

clean:
	rm -rf report/build report/.build-* report/.cache .pytest_cache

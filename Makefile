# drillctl: make run | make test | make bench | make lint
PY ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
WARM := $(VENV)/.kernels-warm

.PHONY: install run test bench lint clean

$(STAMP): pyproject.toml
	@command -v $(PY) >/dev/null 2>&1 || { echo "need $(PY) (Python 3.11) on PATH" >&2; exit 1; }
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

# Compile the numba kernels into their on-disk cache (__pycache__ beside the sources) now,
# not at the user's first sweep (and byte-compile the package); again whenever a kernel
# source changes.  numba checks a cached function against its own source file only, not
# against the modules it inlines, so the cache is cleared first.
$(WARM): $(STAMP) $(wildcard drillctl/kernels/*.py)
	rm -f drillctl/kernels/__pycache__/*.nbi drillctl/kernels/__pycache__/*.nbc
	$(BIN)/python -m compileall -q drillctl
	$(BIN)/python -m drillctl.warm
	touch $(WARM)

install: $(STAMP) $(WARM)

# The main job: the paper's Table 3 study into the embedded database data/db/, its result,
# then the paper reproduction report (claims C1-C6); the last line printed is its path.
run: $(WARM)
	$(BIN)/drillctl sweep studies/paper-table3-lfm.toml
	$(BIN)/drillctl runs show paper-table3-lfm --columns controller,gain_basis,status,delay_min,inc_settling_time_min,azi_settling_time_min,azi_final_abs_error_rad,azi_oscillations,azi_delay_margin_min,loops_stable
	$(BIN)/drillctl reproduce

# The kernels compiled once into their cache first (not once per test worker), then the
# suite on every core, the tests of one file in one worker (their module fixtures built once).
test: $(WARM)
	$(BIN)/python -m pytest -q -n auto --dist loadfile

bench: $(STAMP)
	$(BIN)/python benchmarks/run.py

# ruff, and no tracked file pointing outside the repository (tools/check_references.py)
lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/python tools/check_references.py

clean:
	rm -rf $(VENV) .pytest_cache build *.egg-info

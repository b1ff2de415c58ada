# Two commands do all set-up: `make demo` renders scenes/demo to renders/demo (frames + mp4),
# `make test` runs the test suite. Both create .venv on first use and reinstall when pyproject.toml changes.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
# e.g. make demo DEMO_FLAGS=--overwrite after changing the demo spec or the renderer (a rerun otherwise resumes)
DEMO_FLAGS ?=

.PHONY: demo test bench lint golden-update system-check clean

$(STAMP): pyproject.toml
	@$(PYTHON) -c 'import sys; sys.exit(sys.version_info < (3, 10))' 2>/dev/null || { echo "error: flythrough needs Python >= 3.10 as '$(PYTHON)' (set PYTHON=python3.11 to choose another)"; exit 1; }
	@$(PYTHON) -c 'import ensurepip, venv' 2>/dev/null || { echo "error: '$(PYTHON) -m venv' cannot create environments; install it: sudo apt-get install python3-venv"; exit 1; }
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test,export,las,ray,edit]'  # every extra, so no test only skips
	@touch $(STAMP)

system-check:
	@sh .ci/check-system

demo: $(STAMP) system-check
	$(BIN)/flythrough render scenes/demo/demo.toml --video $(DEMO_FLAGS)

test: $(STAMP) system-check
	$(BIN)/lint-imports  # the layers contract in pyproject.toml
	$(BIN)/python -m pytest

bench: $(STAMP) system-check
	$(BIN)/python -m pytest tests/benchmarks -s -o python_files="bench_*.py" --bench-json .bench/latest.json

lint: $(STAMP)
	$(BIN)/ruff check .

golden-update: $(STAMP) system-check
	$(BIN)/python -m pytest tests/test_golden_images.py tests/test_golden_flight.py --update-golden

clean:
	rm -rf $(VENV) build *.egg-info

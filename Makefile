# Two commands do all set-up: `make demo` renders scenes/demo to renders/demo (frames + mp4) with only what
# rendering needs, `make test` adds every extra and runs the test suite. Both create .venv on first use and
# reinstall when pyproject.toml changes.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
RENDER_STAMP := $(VENV)/.installed-render
# e.g. make demo DEMO_FLAGS=--overwrite after changing the demo spec or the renderer (a rerun otherwise resumes)
DEMO_FLAGS ?=

.PHONY: demo test bench lint docs golden-update system-check clean

$(BIN)/python:
	@$(PYTHON) -c 'import sys; sys.exit(sys.version_info < (3, 10))' 2>/dev/null || { echo "error: flythrough needs Python >= 3.10 as '$(PYTHON)' (set PYTHON=python3.11 to choose another)"; exit 1; }
	@$(PYTHON) -c 'import ensurepip, venv' 2>/dev/null || { echo "error: '$(PYTHON) -m venv' cannot create environments; install it: sudo apt-get install python3-venv"; exit 1; }
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

# what rendering needs: the demo installs only this
$(RENDER_STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .
	@touch $(RENDER_STAMP)

# every extra, so no test only skips; it includes the render install
$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[test,export,las,ray,edit]'
	@touch $(STAMP) $(RENDER_STAMP)

system-check:
	@sh .ci/check-system

demo: $(RENDER_STAMP) system-check
	$(BIN)/flythrough render scenes/demo/demo.toml --video $(DEMO_FLAGS)

test: $(STAMP) system-check
	$(BIN)/lint-imports  # the layers contract in pyproject.toml
	$(BIN)/python -m pytest -n auto --dist loadgroup  # every core (tests/conftest.py)

bench: $(STAMP) system-check
	$(BIN)/python -m pytest tests/benchmarks -s -o python_files="bench_*.py" --bench-json .bench/latest.json

docs: $(STAMP)  # docs/spec.md from the spec's own field docs (tests/test_docs.py checks it is current)
	$(BIN)/python -m flythrough.spec.reference > docs/spec.md

lint: $(STAMP)
	$(BIN)/ruff check .

golden-update: $(STAMP) system-check
	$(BIN)/python -m pytest tests/test_golden_images.py tests/test_golden_flight.py --update-golden

clean:
	rm -rf $(VENV) build *.egg-info

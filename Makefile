# dhc-bench: two commands do all the set-up.
#   make demo   - create .venv, install, run the benchmark demo (figures, metrics, leaderboard)
#   make test   - create .venv, install with the dev extras, run the test suite
#   make fuzz   - 10,000 fuzzed configs, reset states and actions in 2 worker processes (a few minutes)
#   make lint / make typecheck - ruff (check and format) / mypy on the packages; `make check` runs both, then the tests
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
OUT    ?= results

export OMP_NUM_THREADS ?= 1
export MKL_NUM_THREADS ?= 1
export MPLBACKEND ?= Agg

.PHONY: demo test test-slow bench fuzz lint typecheck check format clean venv

venv: $(STAMP)

$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -c constraints.txt -e '.[dev,dask,stats,control,tune,contrib]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/dhc-bench demo --out $(OUT)

test: $(STAMP)
	$(BIN)/python -m pytest -n 2 -q

test-slow: $(STAMP)
	$(BIN)/python -m pytest -n 2 -q -m slow

bench: $(STAMP)
	$(BIN)/dhc-bench bench

fuzz: $(STAMP)
	$(BIN)/dhc-bench fuzz --cases 10000 --workers 2

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

# mypy reads the packages under the names they are imported by (.ci/package_tree.py links the
# folders as the wheel installs them); its settings and baseline are pyproject.toml's [tool.mypy]
# sections, its cache .mypy_cache/ (reruns check only what changed).
typecheck: $(STAMP)
	rm -rf build/typecheck
	$(BIN)/python .ci/package_tree.py build/typecheck
	cd build/typecheck && $(CURDIR)/$(BIN)/mypy --config-file $(CURDIR)/pyproject.toml \
		--cache-dir $(CURDIR)/.mypy_cache dhc_env dhc_bench

# what CI runs: the code checks, then the tests
check: lint typecheck test

format: $(STAMP)
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

clean:
	rm -rf $(VENV) .pytest_cache build *.egg-info

# doorway: `make demo` and `make test` both create the virtual environment if it is missing.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
# pytest worker processes (pytest-xdist): the suite's physics and NLP tests are one core each
TEST_WORKERS ?= 2

.PHONY: demo test test-slow lint clean

$(BIN)/doorway: pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[dev,sim,ros,view,dask]'
	touch $(BIN)/doorway

demo: $(BIN)/doorway
	MPLBACKEND=Agg $(BIN)/doorway demo -o doorway-demo
	for s in husky-push husky-push-right husky-pull husky-pull-right husky-pull-corridor husky-pull-corridor-push husky-push-closer; do \
	  MPLBACKEND=Agg $(BIN)/doorway simulate examples/husky/$$s.toml --no-video -o doorway-demo/sim-$$s || exit 1; \
	done

test: $(BIN)/doorway
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/ruff format --check src tests benchmarks
	MPLBACKEND=Agg $(BIN)/python -m pytest -q -n $(TEST_WORKERS)

# the headless-browser check of the HTML replay (needs Debian's chromium)
test-slow: $(BIN)/doorway
	MPLBACKEND=Agg $(BIN)/python -m pytest -q -n $(TEST_WORKERS) -m slow

lint: $(BIN)/doorway
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/ruff format --check src tests benchmarks

clean:
	rm -rf $(VENV) doorway-demo doorway-bench build src/*.egg-info .pytest_cache

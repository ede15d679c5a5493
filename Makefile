# The two commands of the README: `make demo` (the paper's scenarios end to end) and `make test`.
# Both create .venv/ on first use and install the project into it, so that .venv/bin/ft is the CLI.
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
PACKAGES := ft_msgs_py ft_scenario ft_node_runtime ft_robot_models ft_sim ft_controller ft_supervisor ros2_ws/ft_bringup
PKG_SOURCES := $(shell find $(PACKAGES) -name setup.py -o -name package.xml 2>/dev/null)
OUT ?= runs/paper
PYTEST_ARGS ?=

.PHONY: demo test test-fast golden-full fuzz-full soak-full graph-long lint bench clean venv

venv: $(VENV)/.installed

$(VENV)/.installed: requirements.txt $(PKG_SOURCES)
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -r requirements.txt
	$(BIN)/python -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation $(foreach p,$(PACKAGES),-e ./$(p))
	@touch $@

demo: venv
	$(BIN)/ft run paper --out $(OUT)

test: venv
	$(BIN)/python -m pytest $(PYTEST_ARGS)

test-fast: venv
	$(BIN)/python -m pytest -m "not graph" $(PYTEST_ARGS)

# The full-size fuzz (1,200 scenario files and --set values, 150 runs, 150 corrupted logs) and soak
# (50 graph runs with a random node killed or stopped); the default suite runs short versions.
fuzz-full: venv
	FT_FUZZ=full $(BIN)/python -m pytest -q -s tests/unit/test_cli_fuzz.py

soak-full: venv
	FT_SOAK=full $(BIN)/python -m pytest -q -s tests/integration/test_soak.py

# The graph tests at the paper's failure onset (4.7 s) where the default suite has it earlier with the
# same stage durations: tests/integration/conftest.py's LONG (about 1.5 min more than those tests alone).
graph-long: venv
	FT_GRAPH_LONG=1 $(BIN)/python -m pytest -q -m graph tests/integration/test_graph_flow.py \
		tests/integration/test_graph_recovery_strategies.py tests/integration/test_graph_determinism.py

# The whole paper report against the golden numbers of main 0da6e10 (tests/golden/; 2 to 4 min).
golden-full: venv
	FT_GOLDEN=full $(BIN)/python -m pytest -q tests/unit/test_golden_summaries.py

lint: venv
	$(BIN)/ruff check .

bench: venv
	$(BIN)/ft bench

clean:
	rm -rf $(VENV) runs .pytest_cache

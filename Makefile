# SkelNav: `make demo` flies the whole mission on loopback on the bundled map, `make test` passes the tests.
# Each target creates .venv/ and installs the pinned dependencies on first use.
PY ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
CONSTRAINTS := requirements/constraints.txt

.PHONY: install demo test test-slow lint bench clean

$(STAMP): pyproject.toml $(CONSTRAINTS) requirements/mavproxy.txt
	@command -v $(PY) >/dev/null 2>&1 || { echo "need $(PY) on PATH" >&2; exit 2; }
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -c $(CONSTRAINTS) -e '.[train,dev]'
	# MAVProxy's own requirements pull a GUI OpenCV and VTK that clash with the headless build: the
	# console ground station needs neither, so it is installed without them (its small deps are pinned above).
	$(BIN)/python -m pip install -q -c $(CONSTRAINTS) --no-deps -r requirements/mavproxy.txt
	$(BIN)/python -m pip install -q -c $(CONSTRAINTS) pyserial defusedxml pynmeagps
	touch $(STAMP)

install: $(STAMP)

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/lint-imports
	$(BIN)/mypy

test: $(STAMP) lint
	$(BIN)/python -m pytest -q

test-slow: $(STAMP)
	$(BIN)/python -m pytest -q -m slow

demo: $(STAMP)
	$(BIN)/python -m ground_tools demo --out out/demo

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_planning.py
	$(BIN)/python benchmarks/bench_skeleton.py
	$(BIN)/python benchmarks/bench_sim.py
	$(BIN)/python benchmarks/bench_train_step.py

clean:
	rm -rf $(VENV) out build *.egg-info

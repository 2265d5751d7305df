# Two commands from a fresh clone: `make demo` and `make test`. Both build .venv first.
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

# Network safety: every process started from here stays on this host, in its own domain.
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
export ROS_DOMAIN_ID ?= 42
export MPLBACKEND ?= Agg

.PHONY: demo test lint bench clean venv

venv: $(STAMP)

$(STAMP): setup.cfg setup.py
	@command -v $(PYTHON) >/dev/null || { echo "error: $(PYTHON) not found; install Python 3.11 or run make PYTHON=/path/to/python3.11"; exit 2; }
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[ros,study,test,data]'
	@touch $(STAMP)

demo: $(STAMP)
	$(BIN)/pedirl-demo

test: $(STAMP)
	$(BIN)/ruff check pedirl_ros test benchmarks
	$(BIN)/python -m pytest -q

lint: $(STAMP)
	$(BIN)/ruff check pedirl_ros test benchmarks

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_showing.py

clean:
	rm -rf $(VENV) build *.egg-info

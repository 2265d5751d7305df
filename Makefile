# Two commands from a fresh clone: `make demo` and `make test`. Both build .venv first.
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

# Network safety: every process started from here stays on this host. The domain: `make demo` uses your
# ROS_DOMAIN_ID (`make demo ROS_DOMAIN_ID=17` works too), else picks a free-looking one in 1..101 itself;
# the tests give every test its own (test/conftest.py). DEMO_ARGS passes options: DEMO_ARGS="--world exp1".
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
export MPLBACKEND ?= Agg

.PHONY: demo test lint bench clean venv browser

venv: $(STAMP)

$(STAMP): setup.cfg setup.py
	@command -v $(PYTHON) >/dev/null || { echo "error: $(PYTHON) not found; install Python 3.11 or run make PYTHON=/path/to/python3.11"; exit 2; }
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[ros,study,test,data]'
	@touch $(STAMP)

demo: $(STAMP)
	$(BIN)/pedirl-demo $(DEMO_ARGS)

test: $(STAMP) browser
	$(BIN)/ruff check pedirl_ros test benchmarks
	$(BIN)/python -m pytest -q

lint: $(STAMP)
	$(BIN)/ruff check pedirl_ros test benchmarks

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_showing.py

# The browser tests (test/study/test_study_browser.py) drive Debian's chromium; installed here where missing.
browser:
	@if [ -x /usr/bin/chromium ]; then :; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
		echo "installing Debian's chromium package for the browser tests"; \
		{ apt-get install -y -q chromium >/dev/null 2>&1 || { apt-get update -q >/dev/null && apt-get install -y -q chromium >/dev/null; }; } \
			|| echo "warning: apt-get could not install chromium: the browser tests will be skipped"; \
	else \
		echo "note: no /usr/bin/chromium, and installing it needs root and apt-get: the browser tests will be skipped"; \
	fi

clean:
	rm -rf $(VENV) build *.egg-info

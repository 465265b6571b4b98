# The two commands of the README. Each does the whole set-up by itself on a fresh
# Debian/Ubuntu machine (root, or a user with sudo).
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)
# Debian packages: open3d's wheel needs libusb-1.0 and libgomp; the native methods need the rest.
APT_PACKAGES := libusb-1.0-0 libgomp1 g++ cmake ninja-build pkg-config \
	libeigen3-dev liboctomap-dev libnanoflann-dev libtbb-dev libgtest-dev python3-venv
PYTEST_ARGS ?=

.PHONY: demo leaderboard test test-slow test-all bench system-deps venv install clean

# The end-to-end job: the simulator suite, every method, demo-out/LEADERBOARD.md with its plots,
# Table I on stdout. It writes only under demo-out/ (untracked): never the committed leaderboard.
demo: install
	$(BIN)/dynbench demo --out demo-out

# Regenerate the committed leaderboard: leaderboard/LEADERBOARD.md and its plots, the records it is
# rendered from (leaderboard/results) and the README's copy of Table I. Commit what it changes.
leaderboard: install
	$(BIN)/dynbench demo --out demo-out --leaderboard leaderboard/LEADERBOARD.md --sample leaderboard/results \
		--readme README.md

test: install
	$(BIN)/pytest -m "not slow" $(PYTEST_ARGS)

# The slow tests alone (interrupted and concurrent batches, the Dask cluster, the examples, the
# full-scale method checks): CI runs them after `make test`.
test-slow: install
	$(BIN)/pytest -m slow $(PYTEST_ARGS)

test-all: install
	$(BIN)/pytest $(PYTEST_ARGS)

bench: install
	$(BIN)/pytest tests/bench --benchmark-only -s $(PYTEST_ARGS)

system-deps:
	@missing=$$(for p in $(APT_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || echo $$p; done); \
	if [ -n "$$missing" ]; then \
		echo "installing system packages: $$missing"; \
		$(SUDO) apt-get update -qq && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq $$missing; \
	fi

$(BIN)/python: | system-deps
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip

venv: system-deps $(BIN)/python
	$(BIN)/pip install -q "scikit-build-core>=0.10" cmake ninja

# A regular (non-editable) install, so the tests see exactly what users get and the source
# folders never shadow the `dynbench` namespace. CMake warnings are errors here.
install: venv
	$(BIN)/pip install -q --no-build-isolation ".[test]" \
		--config-settings=cmake.define.DYNBENCH_WERROR=ON

clean:
	rm -rf build $(VENV) demo-out

# One-command set-up and the project's main jobs. Every target creates .venv/ and installs what
# is missing first, so `make demo` and `make test` work on a fresh clone.
# PLATFORM=noble: the real Jazzy platform's versions (Ubuntu 24.04: Python 3.12, numpy 1.26.4,
# scipy 1.11.4; requirements.txt's `# noble:` pins) in a venv of its own, and `make test` there
# leaves out the tests marked os_level (OS-level process behaviour, the same on every Python:
# docs/development.md, "What the Noble run covers"); TEST_SELECT= runs them too.
PLATFORM ?= default
ifeq ($(PLATFORM),noble)
PYTHON ?= python3.12
VENV ?= .venv-noble
TEST_SELECT ?= -m 'not os_level'
else
PYTHON ?= python3
VENV ?= .venv
TEST_SELECT ?=
endif
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# The installer: uv, pip's interface with parallel downloads (a fresh venv in about 1 min, against
# 2.5 min with pip on the development machine); byte-compiled as pip does.
UV_VERSION := 0.13.15
UV_INSTALL := $(BIN)/uv pip install --quiet --no-cache --compile-bytecode --python $(BIN)/python
OUT ?= out
# Every rclpy process runs in a loopback-only network namespace (no DDS packet leaves the machine).
LOOPBACK := tools/loopback-run

PY_PACKAGES := balancer_plant balancer_control balancer_bringup_scripts
SOURCES := $(shell find $(PY_PACKAGES) -name '*.py' -o -name 'setup.py' -o -name '*.yaml') requirements.txt

.PHONY: install demo test lint bench clean

$(STAMP): requirements.txt $(foreach p,$(PY_PACKAGES),$(p)/setup.py) \
		$(addprefix balancer_msgs/,CMakeLists.txt package.xml pyproject.toml) $(wildcard balancer_msgs/msg/*.msg balancer_msgs/srv/*.srv)
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	tools/requirements $(PLATFORM) > $(VENV)/requirements.txt
	$(BIN)/pip install --quiet --disable-pip-version-check uv==$(UV_VERSION)
	$(UV_INSTALL) -r $(VENV)/requirements.txt
	$(UV_INSTALL) --no-deps --no-build-isolation ./balancer_msgs
	$(UV_INSTALL) --no-deps $(foreach p,$(PY_PACKAGES),-e ./$(p))
	touch $(STAMP)

install: $(STAMP)

# The main job: the paper's Fig. 3 on the ROS graph (plant, sensor, controller and reference
# nodes as processes, lockstep), recorded to a bag; metrics table, plot next to the bag.
demo: $(STAMP)
	rm -rf $(OUT)/straighten/bag
	$(LOOPBACK) $(BIN)/balancer-bringup straighten --bag $(OUT)/straighten/bag
	$(BIN)/balancer-bag metrics $(OUT)/straighten/bag --json $(OUT)/straighten/metrics.json > /dev/null

test: $(STAMP)
	$(LOOPBACK) $(BIN)/pytest $(TEST_SELECT)

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/mypy $(foreach p,$(PY_PACKAGES),$(p)/$(p)) test

# Benchmarks (docs/performance.md): tables on stdout, JSON in bench/results/; never fails on a
# timing. `python -P` needs bench installed (the working directory is not on sys.path).
bench: $(STAMP)
	$(BIN)/python -P -c 'import bench' 2>/dev/null || $(BIN)/pip install --quiet --disable-pip-version-check --no-deps -e ./bench
	$(BIN)/python -P -m bench $(BENCH_ARGS)

clean:
	rm -rf .venv .venv-noble $(OUT) build install log

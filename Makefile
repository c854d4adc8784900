# One-command set-up and the project's main jobs. Every target creates .venv/ and installs what
# is missing first, so `make demo` and `make test` work on a fresh clone.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
OUT ?= out
# Every rclpy process runs in a loopback-only network namespace (no DDS packet leaves the machine).
NETNS := unshare -n sh -c
LOOPBACK_ENV := ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST

PY_PACKAGES := balancer_plant balancer_control balancer_bringup_scripts
SOURCES := $(shell find $(PY_PACKAGES) -name '*.py' -o -name 'setup.py' -o -name '*.yaml') requirements.txt

.PHONY: install demo test lint bench clean

$(STAMP): requirements.txt $(foreach p,$(PY_PACKAGES),$(p)/setup.py) \
		$(addprefix balancer_msgs/,CMakeLists.txt package.xml pyproject.toml) $(wildcard balancer_msgs/msg/*.msg)
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --disable-pip-version-check -r requirements.txt
	$(BIN)/pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation ./balancer_msgs
	$(BIN)/pip install --quiet --disable-pip-version-check --no-deps $(foreach p,$(PY_PACKAGES),-e ./$(p))
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	rm -rf $(OUT)/straighten/bag
	$(BIN)/balancer-sim run straighten --out $(OUT)/straighten --json $(OUT)/straighten/metrics.json --bag $(OUT)/straighten/bag

test: $(STAMP)
	$(NETNS) 'ip link set lo up; $(LOOPBACK_ENV) $(BIN)/pytest'

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/mypy $(foreach p,$(PY_PACKAGES),$(p)/$(p)) test

# Benchmarks (docs/performance.md): tables on stdout, JSON in bench/results/; never fails on a
# timing. `python -P` needs bench installed (the working directory is not on sys.path).
bench: $(STAMP)
	$(BIN)/python -P -c 'import bench' 2>/dev/null || $(BIN)/pip install --quiet --disable-pip-version-check --no-deps -e ./bench
	$(BIN)/python -P -m bench $(BENCH_ARGS)

clean:
	rm -rf $(VENV) $(OUT) build install log

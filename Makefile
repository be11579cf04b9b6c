# hydro: two commands set everything up on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
# numba's on-disk cache for every target (the demo, the tests as conftest.py sets it, the bench)
export NUMBA_CACHE_DIR ?= $(CURDIR)/$(VENV)/numba_cache
PACKAGES := hydro_common hydro_ros hydro_plant hydro_observer hydro_controller ros_ws/src/hydro_bringup
PKG_SOURCES := $(foreach p,$(PACKAGES),$(p)/setup.py $(p)/package.xml)
TESTS := $(wildcard hydro_common/test hydro_ros/test hydro_plant/test hydro_observer/test hydro_controller/test ros_ws/src/hydro_bringup/test tests)

.PHONY: venv demo experiments test test-fast lint build bench soak clean

venv: $(STAMP)

# Re-installs only when the pinned set or a package's metadata changed.
$(STAMP): requirements.txt $(PKG_SOURCES)
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -r requirements.txt
	$(PY) -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation \
		$(foreach p,$(PACKAGES),-e $(p))
	@# setup.cfg puts ROS executables in $(VENV)/lib/<pkg>/ (as ros2 run expects); put hydro on PATH
	ln -sf ../lib/hydro_bringup/hydro $(VENV)/bin/hydro
	@# compile the numba kernels into their on-disk cache (cache=True) once, as a build would,
	@# where the tests and the nodes load them (about 70 s of CPU; a source changed since
	@# compiles again on first use)
	@echo "compiling the numba kernels (about a minute)..."
	@for s in nominal offshore multi_axis; do \
		$(VENV)/bin/hydro sim --scenario $$s --controller all --duration 0.01 >/dev/null || exit 1; done
	@$(VENV)/bin/hydro sim --scenario nominal --observer bilinear --duration 0.01 >/dev/null
	@for s in mismatch multi_axis_robust; do $(VENV)/bin/hydro sweep --scenario $$s --duration 0.01 \
		--samples 2 --vary payload_factor=0.9:1.1 --controller all >/dev/null 2>&1 || exit 1; done
	@touch $(STAMP)

# The main job: the node suite over DDS on the demo scenario (mismatch + wave slams), lockstep,
# recorded to bags/demo/ (a rosbag2 bag), with the summary and figures next to it.
demo: venv
	rm -rf bags/demo bags/demo_logs
	$(VENV)/bin/hydro launch --scenario demo --record bags/demo --json bags/demo_summary.json \
		--plot bags/demo_figures.png --node-logs bags/demo_logs
	$(VENV)/bin/hydro bag info bags/demo
	$(VENV)/bin/hydro plot bags/demo -o bags/demo_recording.png

# The paper's three experiments offline, and their several-axis analogues, with figures (results/).
experiments: venv
	@mkdir -p results
	for s in nominal mismatch impact multi_axis_nominal multi_axis; do \
		$(VENV)/bin/hydro sim --scenario $$s --json results/$$s.json --plot results/$$s.png || exit 1; done

# Every test, the ament linter tests (test_flake8.py, test_pep257.py in each package) included:
# what CI's .ci/run calls. Two passes: every test but the realtime ones on JOBS workers
# (pytest-xdist; the DDS tests first, each worker on a ROS domain of its own, the tests of one
# module-scoped launch on one worker), then the realtime tests (a loop at 1 kHz on the wall
# clock) one at a time beside nothing else; both always run, and it fails if either does.
JOBS ?= 2
test: venv
	@status=0; \
	$(PY) -m pytest -q -n $(JOBS) --dist loadgroup -m "not realtime" --durations=15 $(TESTS) \
		|| status=1; \
	$(PY) -m pytest -q -m realtime --durations=6 $(TESTS) || status=1; \
	exit $$status

# The fast tier, in under 2 minutes: no test that starts ROS 2 nodes or DDS (marked dds), nor the
# long simulations and the tests that start many hydro processes (marked slow); the linters run.
test-fast: venv
	$(PY) -m pytest -q -n $(JOBS) -m "not dds and not slow" $(TESTS)

# flake8 and pep257 over each package (marked linter, as in ros2/examples), as colcon test runs
# them (each in its package's directory); then mypy over the numeric packages (mypy.ini) and ruff
# over the whole tree, the tests included (ruff.toml): tests/test_typing.py, marked linter too.
lint: venv
	$(PY) -m pytest -q -m linter $(TESTS)

build: venv
	cd ros_ws && ../$(VENV)/bin/colcon build --base-paths src --event-handlers console_cohesion-

# Every benchmark (docs/benchmarks.md), then the 10-minute realtime soak (docs/soak.md).
bench: venv
	$(PY) -m hydro_bringup.bench
	$(PY) -m hydro_bringup.bench.soak

soak: venv
	$(PY) -m hydro_bringup.bench.soak

clean:
	rm -rf $(VENV) ros_ws/build ros_ws/install ros_ws/log
	find . -name __pycache__ -prune -exec rm -rf {} + ; find . -name '*.egg-info' -prune -exec rm -rf {} +

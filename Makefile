# The two commands of the README: each sets up .venv on first use, then runs.
VENV := .venv
PY := $(VENV)/bin/python
# the extras installed: `make test EXTRAS=dev,cluster` adds Ray (CI does; the tests that need it
# are skipped, saying so, without it)
EXTRAS ?= dev
COMMA := ,
STAMP := $(VENV)/.installed-$(subst $(COMMA),+,$(EXTRAS))
CORE_MATH := services/harvest/arm/kinematics.py services/harvest/arm/ik.py \
	services/harvest/reach/config.py services/harvest/reach/indices.py \
	services/harvest/reach/workspace.py services/harvest/reach/build.py \
	services/harvest/reach/map_file.py services/harvest/reach/cache.py \
	services/harvest/reach/criterion.py worldmap \
	services/navigation/planner.py services/navigation/follower.py \
	services/perception/camera_calibration.py services/perception/hand_eye.py \
	services/perception/localise.py services/perception/fruit_map.py \
	services/harvest/selection.py services/harvest/pick \
	services/sim/drive.py services/sim/trajectory.py services/sim/clearance.py \
	services/perception/canopy.py \
	services/harvest/views

.PHONY: demo test lint typecheck bench mutate clean

$(STAMP): pyproject.toml
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	# no byte-compiling of every installed file (a third of the set-up): imports compile
	# what they use, once
	$(PY) -m pip install --quiet --no-compile -e '.[$(EXTRAS)]'
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/orchard demo --system irm

# every tier in one run of two workers, end to end first: its fleets are the longest tests, and
# the short unit and integration tests fill the gaps they leave (two runs one after the other
# left a core idle at each one's tail). A module that shares one fleet among its tests keeps them
# on one worker (its xdist_group); what two modules share is made once (tests/e2e/conftest.py).
test: $(STAMP)
	$(PY) -m pytest -q -n 2 --dist loadgroup tests/e2e tests/unit tests/integration

lint: $(STAMP)
	$(VENV)/bin/ruff check .

typecheck: $(STAMP)
	$(VENV)/bin/mypy schemas fabric deploy $(CORE_MATH)

bench: $(STAMP)
	$(PY) benchmarks/run.py
	$(PY) benchmarks/reachability.py
	$(PY) benchmarks/pick.py
	$(PY) benchmarks/detector.py
	$(PY) benchmarks/soak.py
	$(PY) benchmarks/mission.py
	$(PY) benchmarks/pace.py
	$(PY) benchmarks/lidar.py
	$(PY) benchmarks/render.py
	$(PY) benchmarks/depth_png.py

# Mutation testing of the core math, the restart policy and the newest rooms (pyproject's
# [tool.mutmut]); not part of CI; its summary: killed / survived / not run per module.
# Bounded by MUTATE_SECONDS; a later run goes on where the last one stopped.
MUTATE_SECONDS ?= 1800
mutate: $(STAMP)
	$(PY) -c "from services.harvest.reach.cache import load_or_build_map; load_or_build_map()"
	timeout $(MUTATE_SECONDS) $(VENV)/bin/mutmut run || test $$? -eq 124
	$(VENV)/bin/mutmut results --all true | $(PY) tests/mutation_summary.py
	$(VENV)/bin/mutmut results

clean:
	rm -rf $(VENV) recordings run mutants

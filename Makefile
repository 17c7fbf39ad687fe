# One-command set-up and jobs. Everything lives in .venv/ at the repo root.
PY      ?= python3.11
VENV    := .venv
VPY     := $(VENV)/bin/python
STAMP   := $(VENV)/.installed
OUT     ?= out

# ROS hygiene for every job started from here: loopback discovery only, logs in a temp folder.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export ROS_LOG_DIR ?= $(or $(TMPDIR),/tmp)/disk_flutter_ros-ros-log
# One BLAS thread per process: the eigen solves are small and the machine has 2 cores.
export OPENBLAS_NUM_THREADS ?= 1
export OMP_NUM_THREADS ?= 1

.PHONY: install demo fleet-demo test lint bench convergence bags clean

install: $(STAMP) ros

$(VENV)/bin/python:
	$(PY) -m venv $(VENV)

$(STAMP): pyproject.toml constraints.txt $(VENV)/bin/python
	$(VPY) -m pip install -q -c constraints.txt -e '.[dev]'
	touch $(STAMP)

.PHONY: ros
ros: $(STAMP)
	@if [ -x scripts/setup_ros.sh ]; then scripts/setup_ros.sh $(VENV); fi

demo: install
	@mkdir -p $(OUT)
	$(VENV)/bin/disk-flutter map --quiet --out $(OUT)/map.json --plot $(OUT)/campbell.png > /dev/null
	$(VENV)/bin/disk-flutter demo --out $(OUT)/demo
	@echo "Campbell diagram: $(OUT)/campbell.png"

# A simulated mill (4 saws x 2 shifts, saw4 losing stiffness, one damaged bag) through
# disk-flutter fleet on a local Dask cluster, calibrating each bag's Young's modulus (the
# demo's drift is an E drop); exit 1 = some bag had errors (the damaged one).
fleet-demo: install
	$(VPY) -m disk_flutter_ros.fleet.demo $(OUT)/fleet-demo/bags
	$(VENV)/bin/disk-flutter fleet $(OUT)/fleet-demo/bags --workers 2 --out $(OUT)/fleet-demo/report \
	  --calibrate-fit youngs_modulus_pa || test $$? -eq 1
	@echo "Fleet report: $(OUT)/fleet-demo/report/index.html"

lint: install
	$(VENV)/bin/ruff check disk_flutter_ros tests benchmarks
	$(VENV)/bin/ruff format --check disk_flutter_ros tests benchmarks
	$(VENV)/bin/mypy

# Two passes: the tests without ROS 2 process timelines on 2 workers (one file per worker
# at a time: each file keeps its own ROS domains and module fixtures), then the ones marked
# `serial` (ROS 2 processes checked against a timeline) alone on the machine.
test: lint
	$(VPY) -m pytest -q -n 2 --dist loadfile -m "not serial" --durations=10
	$(VPY) -m pytest -q -m serial --durations=10

bench: install
	$(VPY) benchmarks/run.py

convergence: install
	$(VPY) benchmarks/convergence.py

# The recorded scenarios in bags/ (deterministic: same seed, same bytes).
bags: install
	for s in runup-through-zone steady-stable sensor-fault critical-pass; do \
	  $(VENV)/bin/disk-flutter sim --scenario $$s --probes 2 --sample-rate-hz 10000 --seed 1 \
	    --out bags/$$s.mcap --force; done
	$(VENV)/bin/disk-flutter sim --scenario lock-in --probes 1 --sample-rate-hz 10000 --seed 1 \
	  --out bags/lock-in.mcap --force
	$(VPY) -m disk_flutter_ros.replay.bagtable bags/README.md

clean:
	rm -rf $(VENV) build $(OUT)

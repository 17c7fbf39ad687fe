# One-command set-up and jobs. Everything lives in .venv/ at the repo root.
PY      ?= python3.11
VENV    := .venv
VPY     := $(VENV)/bin/python
STAMP   := $(VENV)/.installed
OUT     ?= out

# ROS hygiene for every job started from here: loopback discovery only, logs in a temp folder.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export ROS_LOG_DIR ?= $(CURDIR)/$(OUT)/ros_log

.PHONY: install demo test lint bench clean

install: $(STAMP) ros

$(VENV)/bin/python:
	$(PY) -m venv $(VENV)

$(STAMP): pyproject.toml $(VENV)/bin/python
	$(VPY) -m pip install -q -e '.[dev]'
	touch $(STAMP)

.PHONY: ros
ros: $(STAMP)
	@if [ -x scripts/setup_ros.sh ]; then scripts/setup_ros.sh $(VENV); fi

demo: install
	@mkdir -p $(OUT)
	$(VENV)/bin/disk-flutter map --out $(OUT)/map.json --plot $(OUT)/campbell.png

lint: install
	$(VENV)/bin/ruff check disk_flutter_ros tests benchmarks
	$(VENV)/bin/ruff format --check disk_flutter_ros tests benchmarks
	$(VENV)/bin/mypy

test: lint
	$(VPY) -m pytest -q

bench: install
	$(VPY) benchmarks/run.py

clean:
	rm -rf $(VENV) build $(OUT)

# hybrid_vs: `make demo` and `make test` take a fresh Debian 12 machine (as root) to ready and
# then run. A second run reinstalls nothing: each step checks what is already there.
SHELL := /bin/bash
.SHELLFLAGS := -e -o pipefail -c
.DEFAULT_GOAL := help

ROOT := $(abspath .)
VENV := $(ROOT)/.venv
WS := $(ROOT)/.ws
STAMPS := $(ROOT)/.stamps
SYSTEM_PYTHON := /usr/bin/python3

# Debian's own ROS 1 packages, Mesa's OpenGL on the CPU through EGL (the simulator's renderer)
# and the tools the tests use (Xvfb, xwd, ImageMagick, ss, ip).
APT_PACKAGES := \
	ros-core catkin catkin-lint rosbash \
	python3-rospy python3-roslaunch python3-rostest librostest-dev python3-rosunit \
	python3-rostopic python3-rosnode python3-rosparam python3-rosservice python3-rosbag \
	python3-std-msgs python3-std-srvs python3-rosgraph-msgs python3-geometry-msgs python3-sensor-msgs \
	python3-stereo-msgs python3-visualization-msgs python3-trajectory-msgs \
	python3-diagnostic-msgs python3-diagnostic-updater python3-message-filters \
	python3-tf2-ros python3-tf2-geometry-msgs python3-pykdl python3-yaml python3-venv \
	ros-robot-state-publisher rviz \
	ros-message-generation ros-std-msgs ros-geometry-msgs ros-actionlib-msgs ros-trajectory-msgs \
	python3-actionlib python3-actionlib-msgs libactionlib-msgs-dev libtrajectory-msgs-dev libstd-msgs-dev libgeometry-msgs-dev \
	libegl1 libegl-mesa0 libgl1-mesa-dri \
	xvfb x11-apps imagemagick iproute2 cmake g++ make

.PHONY: help setup apt venv workspace demo test unit-tests ros-tests e2e-tests bench lint clean

help:
	@echo "make demo   install what is missing, build, run the simulated workcell demo"
	@echo "make test   install what is missing, build, run every test (pytest, rostest, the two-host end-to-end test)"
	@echo "make bench  run the benchmarks and write bench/results.json"
	@echo "make lint   catkin_lint, ruff and mypy (make test runs it first)"

setup: apt venv workspace

# apt-get only what is missing; `apt-get update` only when something is.
apt:
	@missing=""; \
	for p in $(APT_PACKAGES); do \
	  dpkg-query -W -f='$${Status}' "$$p" 2>/dev/null | grep -q "install ok installed" || missing="$$missing $$p"; \
	done; \
	if [ -n "$$missing" ]; then \
	  echo "apt-get install:$$missing"; \
	  export DEBIAN_FRONTEND=noninteractive; \
	  apt-get update -q && apt-get install -y -q --no-install-recommends $$missing; \
	else echo "apt: all Debian packages present"; fi

venv: $(STAMPS)/venv

$(STAMPS)/venv: requirements.txt
	@[ -x $(SYSTEM_PYTHON) ] || { echo "need $(SYSTEM_PYTHON) (Debian's python3)"; exit 1; }
	@[ -x $(VENV)/bin/python ] || $(SYSTEM_PYTHON) -m venv --system-site-packages $(VENV)
	$(VENV)/bin/pip install -q --disable-pip-version-check -r requirements.txt
	@mkdir -p $(STAMPS) && touch $@

# A catkin workspace in .ws with this repository linked into its src/.
workspace: venv
	@mkdir -p $(WS)/src
	@[ -L $(WS)/src/hybrid_vs ] || ln -s $(ROOT) $(WS)/src/hybrid_vs
	@# control_msgs, controller_manager_msgs and ur_dashboard_msgs (not in Debian): the package's own
	@# copy of the definitions it speaks, unless installed
	@for pkg in control_msgs controller_manager_msgs ur_dashboard_msgs; do \
	  [ -e /usr/share/$$pkg ] || [ -L $(WS)/src/$$pkg ] || ln -s $(ROOT)/vendor/$$pkg $(WS)/src/$$pkg; done
	cd $(WS) && catkin_make -DPYTHON_EXECUTABLE=$(VENV)/bin/python -DCATKIN_ENABLE_TESTING=ON \
	  -DCMAKE_BUILD_TYPE=Release > $(WS)/catkin_make.log 2>&1 \
	  || { tail -40 $(WS)/catkin_make.log; exit 1; }
	@echo "workspace: built in $(WS) (log: $(WS)/catkin_make.log)"

# The ball-touching experiment (Table I) in hybrid mode through roslaunch; the runner prints our
# figures beside the paper's. DEMO_TRIALS=4 make demo for a short one.
DEMO_TRIALS ?= 22
# roslaunch exits 0 however its nodes ended: the demo fails unless the runner wrote a summary of
# every trial during this run.
demo: setup
	@mkdir -p $(ROOT)/results/demo && touch $(ROOT)/results/demo/.demo_started
	. ./env.sh && roslaunch hybrid_vs experiment.launch scenario:=ball mode:=hybrid trials:=$(DEMO_TRIALS) \
	  results_dir:=$(ROOT)/results/demo
	@. ./env.sh && python -c 'import json, pathlib, sys; d = pathlib.Path("$(ROOT)/results/demo"); \
	  s = d / "summary.json"; fresh = s.exists() and s.stat().st_mtime >= (d / ".demo_started").stat().st_mtime; \
	  n = json.loads(s.read_text())["trials"] if fresh else 0; \
	  print(f"demo: {n} of $(DEMO_TRIALS) trials in {s}" if fresh else f"demo: no new {s}"); \
	  sys.exit(0 if n == $(DEMO_TRIALS) else 1)'

unit-tests: setup
	. ./env.sh && python -m pytest -q tests/unit

ros-tests: setup
	. ./env.sh && tests/run_ros_tests.sh $(WS)

e2e-tests: setup
	. ./env.sh && python -m pytest -q tests/e2e

test: setup lint
	. ./env.sh && python -m pytest -q --durations=10 tests/unit
	. ./env.sh && tests/run_ros_tests.sh $(WS)
	. ./env.sh && python -m pytest -q tests/e2e

bench: setup
	. ./env.sh && python bench/run.py --json bench/results.json

# catkin_lint on the package, ruff on all its Python (scripts/ included), mypy on the cores.
lint: setup
	cd $(WS)/src && catkin_lint --strict -W2 hybrid_vs
	. ./env.sh && ruff check
	. ./env.sh && mypy

clean:
	rm -rf $(WS) $(STAMPS)

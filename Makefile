# Entry points of the workspace. Every target sets itself up first
# (scripts/setup.sh is idempotent and returns at once when nothing changed).
SHELL := /bin/bash
.DEFAULT_GOAL := help

# Extra pytest arguments, e.g.  make test PYTEST_ARGS='-k pubsub -x'
PYTEST_ARGS ?=

.PHONY: help setup demo test clean

help:
	@echo "make demo   set up, then run the main job (exo-predict model --urdf build/human.urdf)"
	@echo "make test   set up, then run all tests (pytest, ROS environment sourced)"
	@echo "make setup  create .venv (pinned packages, ROS 2 Jazzy wheels) and colcon-build ros2_ws"
	@echo "make clean  remove .venv, ros2_ws/{build,install,log} and build/"

setup:
	@scripts/setup.sh

demo: setup
	@mkdir -p build
	@scripts/run.sh exo-predict model --urdf build/human.urdf

test: setup
	@scripts/test.sh $(PYTEST_ARGS)

clean:
	rm -rf .venv ros2_ws/build ros2_ws/install ros2_ws/log build

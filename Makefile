# The two commands of this project: `make demo` and `make test` (see README.md).
SHELL := /bin/bash
.PHONY: setup demo test lint clean

setup:
	@bash scripts/setup.sh

demo: setup
	@bash -c '. scripts/env.sh && uav-planner demo --out-dir out/demo'

test: setup
	@bash scripts/run_tests.sh

clean:
	rm -rf ros2_ws/build ros2_ws/install ros2_ws/log out

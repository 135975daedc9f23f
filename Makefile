# The two commands of this project: `make demo` and `make test` (see README.md).
SHELL := /bin/bash
.PHONY: setup demo test lint clean figures reproduce

setup:
	@bash scripts/setup.sh

demo: setup
	@bash -c '. scripts/env.sh && uav-planner demo --out-dir out/demo'

test: setup
	@bash scripts/run_tests.sh

figures: setup
	@bash -c '. scripts/env.sh && python -m uav_priority_planner.paper.figures --out-dir docs/figures'

reproduce: setup
	@bash -c '. scripts/env.sh && python -m uav_priority_planner.paper.reproduce --out docs/reproduction.md --figures-dir docs/figures'

clean:
	rm -rf ros2_ws/build ros2_ws/install ros2_ws/log out

#!/usr/bin/env bash
# Install the benchmark-only dependencies apart from the project venv:
# - OR-Tools into .bench/ortools: it needs protobuf 6, the project's MAVSDK protobuf 7. Only
#   bench/ortools_order.py uses them, in a subprocess with .bench/ortools first on its path.
# - extremitypathfinder, pyvisgraph and networkx into .bench/transit (without their
#   dependencies: extremitypathfinder declares numpy<2 but runs on the project's numpy).
#   Only bench/bench_transit.py uses them, with .bench/transit last on its path.
set -eo pipefail
cd "$(dirname "$0")/.."
. scripts/env.sh
python -m pip install --quiet --no-deps --target .bench/ortools \
    ortools==9.15.6755 protobuf==6.33.6 absl-py==2.5.1 immutabledict==4.3.1
python -m pip install --quiet --no-deps --target .bench/transit \
    extremitypathfinder==2.7.2 pyvisgraph==0.2.1 networkx==3.6.1
echo "benchmark dependencies in .bench/ortools and .bench/transit"

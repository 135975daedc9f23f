#!/usr/bin/env bash
# Run an autopilot SITL (ArduCopter, or PX4 with its SIH quadrotor) at a home position until
# Ctrl-C, and print the URL and profile to upload missions to it, e.g.
#   scripts/sitl.sh px4 --home 60.1699,24.9384,30
#   scripts/sitl.sh ardupilot --plan plan.json --speedup 10
# Options: scripts/sitl.sh --help. Paths in the arguments are relative to the caller's folder.
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
# shellcheck disable=SC1091
. "$root/scripts/env.sh"
# The checkout's code first, as the tests run it (no rebuild of the workspace needed).
export PYTHONPATH="$root/ros2_ws/src/uav_priority_planner${PYTHONPATH:+:$PYTHONPATH}"
exec python -m uav_priority_planner.mavlink.sitl "$@"

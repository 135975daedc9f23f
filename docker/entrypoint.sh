#!/usr/bin/env bash
# Entry point of the docker/Dockerfile image: put ROS 2 Jazzy and the built workspace on the
# environment, then run the command given (by default the image's CMD: the bringup entry point).
set -e
# No `set -u`: the setup scripts read variables that may be unset. The `--` keeps this script's
# arguments away from them (as the official ros_entrypoint.sh does).
# shellcheck disable=SC1091
source /opt/ros/jazzy/setup.bash --
# shellcheck disable=SC1091
source "${UAV_WS:-/opt/uav_ws}/install/setup.bash" --
exec "$@"

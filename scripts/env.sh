# Source this file (". scripts/env.sh") after `make demo` or `make test`: it puts the project
# venv, the built ROS 2 workspace and the `uav-planner` command on this shell's PATH, and keeps
# DDS discovery on this machine.
_uav_root=$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")/.." && pwd)
if [ ! -f "$_uav_root/ros2_ws/install/setup.bash" ]; then
  echo "scripts/env.sh: run 'make demo' or 'make test' first (no built workspace yet)" >&2
else
  # shellcheck disable=SC1091
  . "$_uav_root/.venv/bin/activate"
  export AMENT_PREFIX_PATH="$_uav_root/.venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
  export CMAKE_PREFIX_PATH="$_uav_root/.venv${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
  # shellcheck disable=SC1091
  . "$_uav_root/ros2_ws/install/setup.bash"
  # The package's executables (uav-planner, bringup, the nodes) live where `ros2 run` looks.
  export PATH="$_uav_root/ros2_ws/install/uav_priority_planner/lib/uav_priority_planner:$PATH"
  export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
fi
unset _uav_root

# syntax=docker/dockerfile:1
# UAV priority planner on ROS 2 Jazzy from apt (Ubuntu 24.04, Python 3.12). From the repo root:
#
#   docker build -f docker/Dockerfile -t uav-priority-planner .
#   docker run --rm -it uav-priority-planner              # CMD: the bringup entry point
#   docker run --rm -it -v "$PWD/data:/data:ro" uav-priority-planner \
#       ros2 launch uav_priority_planner bringup.launch.py \
#       map_file:=/data/map.osm.pbf vehicle_url:=udpout:127.0.0.1:14540
#
# This file cannot be built on the project's development machines (no Docker engine there);
# tests/test_docker_lint.py lints it with hadolint and checks it against requirements.lock.
#
# The repo's requirements.lock is NOT installed here: it pins ROS 2 as cp311 PyPI wheels for the
# venv that scripts/setup.sh makes. This image takes ROS 2 from the ROS apt repository that the
# base image has configured, and only the non-ROS Python dependencies from PyPI, at the lock's
# versions.
FROM ros:jazzy-ros-base-noble

LABEL org.opencontainers.image.title="uav-priority-planner" \
      org.opencontainers.image.description="Priority-aware LoS mission planning for an emergency-response UAV (ROS 2 Jazzy)" \
      org.opencontainers.image.licenses="Apache-2.0"

SHELL ["/bin/bash", "-o", "pipefail", "-c"]

# System and ROS 2 packages. Most already come with ros-base; they are named so that the image
# does not depend on what a given base-image build happens to include.
# DL3008 (pin apt versions) is ignored on purpose: the ROS apt repository keeps only the latest
# build of each ros-jazzy-* package (every sync replaces the previous one), so exact pins would
# make the build fail at the next sync; the base image tag fixes the distribution (Jazzy, noble).
# hadolint ignore=DL3008
RUN apt-get update \
 && apt-get install -y --no-install-recommends \
      build-essential \
      python3-colcon-common-extensions \
      python3-pip \
      ros-jazzy-ament-cmake \
      ros-jazzy-common-interfaces \
      ros-jazzy-launch-ros \
      ros-jazzy-rclpy \
      ros-jazzy-rmw-fastrtps-cpp \
      ros-jazzy-ros2launch \
      ros-jazzy-ros2run \
      ros-jazzy-rosidl-default-generators \
      ros-jazzy-rosidl-default-runtime \
 && rm -rf /var/lib/apt/lists/*

# Non-ROS Python dependencies, at the versions of requirements.lock. A pip resolution for
# CPython 3.12 on manylinux x86_64 found a wheel for each at that version and this exact set as
# the dependency closure of the first 12 (other architectures were not checked), hence
# --no-deps. setuptools is left out on purpose: colcon builds with Ubuntu's python3-setuptools,
# and pyrosm (the only one needing it) asks for setuptools>=18.
# --break-system-packages: Ubuntu 24.04's pip refuses system-wide installs without it (PEP 668).
# --ignore-installed: some of these (python-dateutil, packaging, ...) are also installed by apt
# without a RECORD file, which pip cannot uninstall; the pip copies go to /usr/local and shadow
# them instead.
RUN python3 -m pip install --no-cache-dir --break-system-packages --ignore-installed --no-deps \
      numpy==2.4.6 \
      scipy==1.17.1 \
      shapely==2.2.0 \
      pymap3d==3.2.0 \
      PyYAML==6.0.4 \
      osmium==4.3.2 \
      pyrosm==0.25.0 \
      pymavlink==2.4.50 \
      mavsdk==4.1.0 \
      rosbags==0.11.9 \
      matplotlib==3.11.2 \
      plotly==7.2.0 \
      numba==0.68.1 \
      llvmlite==0.50.0 \
      trimesh==5.2.4 \
      embreex==4.4.0.post1 \
      ray==2.61.0 \
      apsw==3.54.1.0 \
      attrs==26.1.0 \
      backports.zstd==1.8.1 \
      certifi==2026.10.19.post1 \
      charset-normalizer==3.5.3 \
      click==8.5.1 \
      contourpy==1.3.3 \
      cycler==0.12.1 \
      fastcrc==0.5.0 \
      filelock==4.7.0 \
      fonttools==4.69.1 \
      geopandas==1.2.1 \
      idna==3.22 \
      jsonschema==4.26.0 \
      jsonschema-specifications==2025.9.1 \
      kiwisolver==1.5.1 \
      lxml==6.2.1 \
      lz4==4.4.5 \
      msgpack==1.2.4 \
      narwhals==2.31.0 \
      packaging==26.4 \
      pandas==3.1.2 \
      pillow==13.0.0 \
      protobuf==7.37.0 \
      pyarrow==26.0.1 \
      pyogrio==0.13.0 \
      pyparsing==3.3.3 \
      pyproj==3.7.2 \
      python-dateutil==4.0.0 \
      python-rapidjson==1.25 \
      referencing==0.37.0 \
      requests==2.34.2 \
      rpds-py==2026.9.1 \
      ruamel.yaml==0.19.1 \
      tqdm==4.70.1 \
      typing_extensions==4.16.0 \
      tzdata==2026.6 \
      urllib3==2.8.0 \
 && python3 -c 'import matplotlib, mavsdk, numpy, osmium, plotly, pyarrow, pymap3d, pymavlink, pyrosm, ray, rosbags, scipy, shapely, yaml'

# The workspace: both packages. Built after the pip step so that rosidl's CMake finds the numpy
# that the nodes import at run time (the generated Python bindings include numpy's headers).
ENV UAV_WS=/opt/uav_ws
WORKDIR /opt/uav_ws
COPY ros2_ws/src src
RUN . /opt/ros/jazzy/setup.bash \
 && colcon build --event-handlers console_direct+ --cmake-args -DBUILD_TESTING=OFF \
 && rm -rf build log

COPY --chmod=0755 docker/entrypoint.sh /usr/local/bin/uav-entrypoint.sh

# All nodes run in this one container: keep DDS discovery on it (override with
# -e ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET to reach nodes in other containers or hosts).
ENV ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST \
    MPLBACKEND=Agg \
    PYTHONUNBUFFERED=1

# An unprivileged user with a fixed numeric id (ROS writes its logs under ~/.ros).
RUN groupadd --gid 10001 uav \
 && useradd --uid 10001 --gid 10001 --create-home --shell /bin/bash uav
USER 10001:10001
WORKDIR /home/uav

ENTRYPOINT ["/usr/local/bin/uav-entrypoint.sh"]
CMD ["ros2", "run", "uav_priority_planner", "bringup"]

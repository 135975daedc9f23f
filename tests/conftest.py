"""
The repo tests' shared setup: the package tests' helpers importable by name, the ROS fixtures.

The helper modules live with the package tests (``ros2_ws/src/uav_priority_planner/test``:
plan_oracle, bag_recorder, ros_domains, ...); their folder goes on sys.path here, so the tests
of this folder import them by name too. Importing ``ros_env`` from ros_domains registers that
fixture (own ROS domain, DDS on loopback) for the tests here; the package tests' conftest.py
imports it from the same module, so both trees share one domain counter.
"""

import pathlib
import sys

PACKAGE_TESTS = str(pathlib.Path(__file__).resolve().parents[1]
                    / 'ros2_ws' / 'src' / 'uav_priority_planner' / 'test')
if PACKAGE_TESTS not in sys.path:
    sys.path.insert(0, PACKAGE_TESTS)

from ros_domains import ros_env  # noqa: E402,F401  (a conftest's fixture: by import)

"""Shared fixtures of the repo-level tests: ROS contexts on their own domain, loopback only."""

import itertools
import os
import pathlib
import sys

import pytest

# Every test that starts nodes keeps DDS on this machine.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
# The package tests' independent plan checker.
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]
                       / 'ros2_ws' / 'src' / 'uav_priority_planner' / 'test'))

_domains = itertools.count()


def next_domain_id() -> int:
    """Return a ROS domain id (1..100) that no other test of this run uses."""
    return 1 + (os.getpid() * 7 + next(_domains)) % 100


@pytest.fixture
def ros_env(tmp_path):
    """Return an environment for subprocesses that start nodes: own domain, loopback."""
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(next_domain_id())
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['ROS_LOG_DIR'] = str(tmp_path / 'ros_log')
    return env

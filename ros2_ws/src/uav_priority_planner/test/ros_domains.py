"""
ROS test fixtures of both test trees: each test on a ROS domain of its own, DDS on loopback.

Used by the package tests (ros/) and the repo tests (``tests/``: the CLI, the nodes and the
graph end to end). Both conftest.py files import :func:`ros_env` from here, which registers
the fixture; tests that need a domain id call :func:`next_domain_id`, imported from here by
name (never ``from conftest import ...``: each tree has a conftest.py, and which one the name
``conftest`` means depends on what pytest loaded last). The module is loaded once per run, so
there is one domain counter for all tests. Importing it keeps DDS discovery on this machine.
A helper of the tests, not a test file.
"""

import itertools
import os

import pytest

# Every test that starts nodes keeps DDS on this machine.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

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

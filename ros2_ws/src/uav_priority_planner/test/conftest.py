"""
The package tests' shared setup: this folder's helpers importable by name, the ROS fixtures.

The tests mirror the package (``core/test_mission.py`` tests ``core/mission.py``,
``core/optimize/test_ga.py`` tests ``core/optimize/ga.py``, ...) and import the helper modules
of this folder by name: plan_oracle, latency_oracle, box_scenes, sample_plans, registry_v1,
bag_recorder, ros_domains. In pytest's default "prepend" import mode a test file's own folder
goes first on sys.path, and this folder only because pytest inserts a conftest's folder when
it loads the conftest; the insert below makes that explicit, so that the helpers import the
same way whichever folder or single file is run, in whatever order (and in importlib mode
too). Test modules do not import each other, except core/geometry/test_los_backends.py from
test_los.py beside it (its own folder, first on sys.path in prepend mode). The test folders
have no __init__.py (setup.py's ``find_packages(exclude=['test'])`` must not find them), so
each test file's basename is unique across this tree and ``tests/``.

Importing ``ros_env`` registers that fixture for the tests below this folder; the repo tests'
conftest.py imports it from the same module, so both trees share one ROS domain counter.
"""

import pathlib
import sys

HELPERS = str(pathlib.Path(__file__).resolve().parent)
if HELPERS not in sys.path:
    sys.path.insert(0, HELPERS)

from ros_domains import ros_env  # noqa: E402,F401  (a conftest's fixture: by import)

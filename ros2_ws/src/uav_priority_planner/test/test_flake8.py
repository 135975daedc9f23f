# Copyright 2017 Open Source Robotics Foundation, Inc.
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.
"""
The ROS 2 package template's flake8 test, over the package and the repo's Python folders.

Besides the package (setup.py, launch/, test/ and the Python package), the repo-level tests/,
bench/ and scripts/ folders are linted too when this package sits in its repo (in a copy of
ros2_ws/src alone, such as the Docker image's, only the package is).
"""

import pathlib

from ament_flake8.main import main_with_errors
import pytest

PACKAGE_DIR = pathlib.Path(__file__).resolve().parents[1]


def _paths():
    """
    Return the directories to lint.

    Returns
    -------
    list of str
        The package directory, then those of tests/, bench/ and scripts/ that exist.

    """
    paths = [PACKAGE_DIR]
    ws = PACKAGE_DIR.parents[1]
    repo = ws.parent
    if ws.name == 'ros2_ws' and (repo / 'Makefile').is_file():
        paths += [repo / name for name in ('tests', 'bench', 'scripts') if (repo / name).is_dir()]
    return [str(path) for path in paths]


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8(monkeypatch):
    # ament_flake8 walks the working directory to find folders to exclude: make that the
    # package, as colcon does, rather than the whole repo with its venv.
    monkeypatch.chdir(PACKAGE_DIR)
    rc, errors = main_with_errors(argv=_paths())
    assert rc == 0, \
        'Found %d code style errors / warnings:\n' % len(errors) + \
        '\n'.join(errors)

"""
Rewrite the build prefix baked into the ROS 2 wheels' CMake exports (idempotent).

The wheels were built under /opt/python/cp311-cp311; their exported targets name that
prefix's Python and numpy include directories, which do not exist here.
"""

import pathlib
import sys
import sysconfig

import numpy

BAKED_PYTHON_INCLUDE = '/opt/python/cp311-cp311/include/python3.11'
BAKED_NUMPY_INCLUDE = '/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include'


def main(venv: str) -> int:
    """Rewrite every CMake file under the venv's share/ that names the baked prefix."""
    replacements = {
        BAKED_NUMPY_INCLUDE: numpy.get_include(),
        BAKED_PYTHON_INCLUDE: sysconfig.get_paths()['include'],
    }
    changed = 0
    for path in pathlib.Path(venv, 'share').rglob('*.cmake'):
        text = path.read_text()
        new = text
        for old, repl in replacements.items():
            new = new.replace(old, repl)
        if new != text:
            path.write_text(new)
            changed += 1
    print(f'[setup] CMake prefix fix: {changed} file(s) rewritten')
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1]))

"""
The numerical core stays free of ROS and MAVLink: no file under core/ imports them.

Every .py file under uav_priority_planner/core/ is parsed (never imported) and each import
statement is checked: ``import x``, ``from x import y``, relative imports (resolved to the
absolute module they name) and ``importlib.import_module('x')`` / ``__import__('x')`` with a
literal name. Forbidden are rclpy, pymavlink, any package whose top-level name ends in
``_msgs``, and the package's own ROS and MAVLink layers (uav_priority_planner.ros and
uav_priority_planner.mavlink), which would bring those in indirectly.
"""

import ast
import pathlib

import pytest

PACKAGE = 'uav_priority_planner'
PACKAGE_DIR = pathlib.Path(__file__).resolve().parents[1] / PACKAGE
CORE_DIR = PACKAGE_DIR / 'core'

#: Fewer core modules than this means the walk below found the wrong folder.
MIN_CORE_MODULES = 5

#: Top-level modules the core must not import.
FORBIDDEN_TOP_LEVEL = ('rclpy', 'pymavlink', 'ray')

#: Parts of this package that talk to ROS, to the vehicle or to Ray.
FORBIDDEN_LAYERS = (PACKAGE + '.ros', PACKAGE + '.mavlink', PACKAGE + '.workers')


def _why_forbidden(name):
    """
    Return why importing the absolute module ``name`` is not allowed in the core.

    Parameters
    ----------
    name
        Dotted absolute module name, e.g. ``geometry_msgs.msg``.

    Returns
    -------
    str or None
        The rule it breaks, or None if the import is allowed.

    """
    top = name.split('.')[0]
    if top in FORBIDDEN_TOP_LEVEL:
        return top
    if top.endswith('_msgs') and len(top) > len('_msgs'):
        return '*_msgs'
    for layer in FORBIDDEN_LAYERS:
        if name == layer or name.startswith(layer + '.'):
            return layer
    return None


def _resolve_from(node, module, is_package):
    """
    Return the absolute module named by a ``from ... import`` statement.

    Parameters
    ----------
    node
        The ``ast.ImportFrom`` node.
    module
        Dotted name of the module that contains the statement.
    is_package
        Whether that module is a package's ``__init__.py``.

    Returns
    -------
    str
        The absolute dotted name; a relative import that climbs above the top-level package
        resolves to its bare module part.

    """
    if node.level == 0:
        return node.module or ''
    parts = module.split('.')
    if not is_package:
        parts = parts[:-1]
    if node.level > 1:
        parts = parts[:len(parts) - (node.level - 1)]
    if node.module:
        parts.append(node.module)
    return '.'.join(parts)


def _dynamic_import_name(node):
    """
    Return the literal module name of an ``importlib.import_module`` or ``__import__`` call.

    Parameters
    ----------
    node
        An ``ast.Call`` node.

    Returns
    -------
    str or None
        The module name, or None if the call is something else or its name is not a literal.

    """
    func = node.func
    if isinstance(func, ast.Attribute):
        called = func.attr
    elif isinstance(func, ast.Name):
        called = func.id
    else:
        return None
    if called not in ('import_module', '__import__') or not node.args:
        return None
    first = node.args[0]
    if isinstance(first, ast.Constant) and isinstance(first.value, str):
        return first.value
    return None


def forbidden_imports(source, module=PACKAGE + '.core.example', is_package=False,
                      filename='<string>'):
    """
    Return the forbidden imports in one module's source.

    Parameters
    ----------
    source
        Python source text.
    module
        Dotted name of the module, used to resolve relative imports.
    is_package
        Whether the source is a package's ``__init__.py``.
    filename
        Name used in syntax errors.

    Returns
    -------
    list of (int, str, str)
        (line, imported module, rule broken), one entry per offending statement.

    Raises
    ------
    SyntaxError
        If the source does not parse.

    """
    found = []
    for node in ast.walk(ast.parse(source, filename=filename)):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = _resolve_from(node, module, is_package)
            # `from pkg import sub` imports pkg.sub when sub is a module.
            names = [base] + [f'{base}.{alias.name}' for alias in node.names]
        elif isinstance(node, ast.Call):
            name = _dynamic_import_name(node)
            names = [name] if name else []
        else:
            continue
        for name in names:
            rule = _why_forbidden(name)
            if rule:
                found.append((node.lineno, name, rule))
                break
    return found


def _core_modules():
    """
    Return the core's Python files with their dotted module names.

    Returns
    -------
    list of (pathlib.Path, str, bool)
        (file, module name, whether it is an ``__init__.py``), sorted by path.

    """
    modules = []
    for path in sorted(CORE_DIR.rglob('*.py')):
        if '__pycache__' in path.parts:
            continue
        parts = list(path.relative_to(PACKAGE_DIR.parent).with_suffix('').parts)
        is_package = parts[-1] == '__init__'
        if is_package:
            parts = parts[:-1]
        modules.append((path, '.'.join(parts), is_package))
    return modules


def test_core_has_modules_to_check():
    modules = _core_modules()
    assert len(modules) >= MIN_CORE_MODULES, (
        f'found only {len(modules)} modules under {CORE_DIR}: is the path right?')


def test_core_imports_no_ros_or_mavlink():
    problems = []
    for path, module, is_package in _core_modules():
        rel = path.relative_to(PACKAGE_DIR.parent)
        try:
            source = path.read_text(encoding='utf-8')
            hits = forbidden_imports(source, module, is_package, str(path))
        except SyntaxError as err:
            problems.append(f'{rel}:{err.lineno}: cannot be parsed: {err.msg}')
            continue
        problems += [f'{rel}:{line}: imports {name} ({rule})' for line, name, rule in hits]
    assert not problems, 'the core must not import ROS or MAVLink:\n' + '\n'.join(problems)


def test_checker_catches_the_forbidden_imports():
    source = '\n'.join([
        'import rclpy',
        'from geometry_msgs.msg import Point',
        'import pymavlink.mavutil',
    ])
    assert forbidden_imports(source) == [
        (1, 'rclpy', 'rclpy'),
        (2, 'geometry_msgs.msg', '*_msgs'),
        (3, 'pymavlink.mavutil', 'pymavlink'),
    ]


@pytest.mark.parametrize('source, module, name', [
    ('import os, rclpy.node as rn', PACKAGE + '.core.frames', 'rclpy.node'),
    ('from rclpy.node import Node', PACKAGE + '.core.frames', 'rclpy.node'),
    ('from pymavlink import mavutil', PACKAGE + '.core.frames', 'pymavlink'),
    ('import uav_planner_msgs.srv', PACKAGE + '.core.frames', 'uav_planner_msgs.srv'),
    ('def f():\n    from std_msgs.msg import Header', PACKAGE + '.core.frames', 'std_msgs.msg'),
    ('from uav_priority_planner.ros import bringup', PACKAGE + '.core.frames',
     PACKAGE + '.ros'),
    ('from ..ros.params import declare_config', PACKAGE + '.core.frames', PACKAGE + '.ros.params'),
    ('from ...mavlink import upload', PACKAGE + '.core.geometry.los', PACKAGE + '.mavlink'),
    ('from .. import mavlink', PACKAGE + '.core.frames', PACKAGE + '.mavlink'),
    ('import importlib\nimportlib.import_module("nav_msgs.msg")', PACKAGE + '.core.frames',
     'nav_msgs.msg'),
])
def test_checker_catches_indirect_forms(source, module, name):
    assert [hit[1] for hit in forbidden_imports(source, module)] == [name]


def test_checker_allows_core_and_scientific_imports():
    source = '\n'.join([
        'import numpy as np',
        'from scipy.special import lambertw',
        'from .errors import InvalidInputError',
        'from . import frames',
        'from ..config import LinkConfig',
        'import messages_msgsx',
        'import _msgs',
    ])
    assert forbidden_imports(source, PACKAGE + '.core.geometry.los') == []

"""
Package metadata that colcon, ament and ``ros2 run`` rely on, checked without building.

Both package.xml files are format 3 and pass catkin_pkg's validation; setup.py (parsed, not
run) finds its packages with find_packages and agrees with package.xml on name and version;
every console_scripts entry point names a module file of the source tree that defines the
function; the launch file starts only executables that setup.py installs; and the test
folders are no packages (find_packages would install them) and mirror the package's folders.
No node is imported here.
"""

import ast
import pathlib

from catkin_pkg.package import parse_package
import pytest

PACKAGE_DIR = pathlib.Path(__file__).resolve().parents[1]
SRC_DIR = PACKAGE_DIR.parent
SETUP_PY = PACKAGE_DIR / 'setup.py'
LAUNCH_FILE = PACKAGE_DIR / 'launch' / 'bringup.launch.py'
PACKAGE_DIRS = ('uav_priority_planner', 'uav_planner_msgs')
LAUNCHED_EXECUTABLES = {'map_server', 'user_registry', 'planner', 'mavlink_bridge'}
TEST_DIR = PACKAGE_DIR / 'test'


def _setup_call():
    """
    Return the ``setup(...)`` call of setup.py and the module's string constants.

    Returns
    -------
    ast.Call, dict
        The call node, and {name: value} of module-level ``NAME = 'text'`` assignments.

    """
    tree = ast.parse(SETUP_PY.read_text(encoding='utf-8'), filename=str(SETUP_PY))
    constants = {}
    for node in tree.body:
        if (isinstance(node, ast.Assign) and len(node.targets) == 1
                and isinstance(node.targets[0], ast.Name)
                and isinstance(node.value, ast.Constant)):
            constants[node.targets[0].id] = node.value.value
    calls = [node for node in ast.walk(tree) if isinstance(node, ast.Call)
             and isinstance(node.func, ast.Name) and node.func.id == 'setup']
    assert len(calls) == 1, f'{SETUP_PY}: expected one setup() call, found {len(calls)}'
    return calls[0], constants


def _keyword(call, name, constants=None):
    """
    Return one keyword argument of a call: its node, or its value for a literal.

    Parameters
    ----------
    call
        The ``ast.Call`` node.
    name
        Keyword name.
    constants
        Module constants to resolve a keyword given as a bare name; None: return the node.

    Returns
    -------
    ast.AST or object
        The value node, or its literal value when ``constants`` is given.

    """
    nodes = [kw.value for kw in call.keywords if kw.arg == name]
    assert nodes, f'setup() has no {name}='
    node = nodes[0]
    if constants is None:
        return node
    if isinstance(node, ast.Name):
        assert node.id in constants, f'setup({name}={node.id}): not a module-level literal'
        return constants[node.id]
    return ast.literal_eval(node)


def _console_scripts():
    """
    Return setup.py's console_scripts entry points.

    Returns
    -------
    list of (str, str, str)
        (command name, module, function), in setup.py order.

    """
    call, constants = _setup_call()
    entry_points = _keyword(call, 'entry_points', constants)
    result = []
    for spec in entry_points.get('console_scripts', []):
        name, _, target = (part.strip() for part in spec.partition('='))
        module, _, function = (part.strip() for part in target.partition(':'))
        result.append((name, module, function))
    return result


CONSOLE_SCRIPTS = _console_scripts()


@pytest.mark.parametrize('directory', PACKAGE_DIRS)
def test_package_xml_is_format_3_and_valid(directory):
    warnings = []
    package = parse_package(str(SRC_DIR / directory), warnings=warnings)
    assert package.package_format == 3
    assert package.name == directory
    assert not warnings, f'catkin_pkg warnings for {directory}: {warnings}'


def test_setup_py_uses_find_packages():
    call, _ = _setup_call()
    packages = _keyword(call, 'packages')
    assert (isinstance(packages, ast.Call) and isinstance(packages.func, ast.Name)
            and packages.func.id == 'find_packages'), \
        f'setup(packages=...) is not a find_packages(...) call: {ast.unparse(packages)}'


def test_test_folders_are_not_packages():
    # find_packages(exclude=['test']) leaves out test/ only: with an __init__.py in test/ and
    # test/core/, 'test.core' would be installed as a package of its own.
    found = sorted(str(p.relative_to(PACKAGE_DIR)) for p in TEST_DIR.rglob('__init__.py'))
    assert not found, f'test folders must not be packages: {found}'


def test_test_folders_mirror_the_package():
    # The test of uav_priority_planner/core/maps/osm.py is under test/core/maps/, and so on.
    package = PACKAGE_DIR / 'uav_priority_planner'
    folders = {path.parent.relative_to(TEST_DIR) for path in TEST_DIR.rglob('test_*.py')}
    assert pathlib.Path('core', 'optimize') in folders, f'no tests found under {TEST_DIR}'
    strays = sorted(str(folder) for folder in folders if not (package / folder).is_dir())
    assert not strays, f'test folders with no package folder of the same path: {strays}'


def test_setup_py_agrees_with_package_xml():
    call, constants = _setup_call()
    package = parse_package(str(PACKAGE_DIR))
    assert _keyword(call, 'name', constants) == package.name
    assert _keyword(call, 'version', constants) == package.version
    assert (PACKAGE_DIR / 'resource' / package.name).is_file(), \
        'the ament index marker resource/<package name> is missing'


def test_there_are_console_scripts():
    names = [name for name, _, _ in CONSOLE_SCRIPTS]
    assert LAUNCHED_EXECUTABLES <= set(names), f'console_scripts: {names}'
    assert len(names) == len(set(names)), f'duplicate console_scripts: {names}'


@pytest.mark.parametrize('name, module, function', CONSOLE_SCRIPTS,
                         ids=[entry[0] for entry in CONSOLE_SCRIPTS])
def test_console_script_target_exists(name, module, function):
    base = PACKAGE_DIR.joinpath(*module.split('.'))
    candidates = [base.with_suffix('.py'), base / '__init__.py']
    found = [path for path in candidates if path.is_file()]
    assert found, (f'entry point {name} = {module}:{function}: no module file '
                   f'({" or ".join(str(p.relative_to(PACKAGE_DIR)) for p in candidates)})')
    assert function, f'entry point {name} names no function'
    tree = ast.parse(found[0].read_text(encoding='utf-8'), filename=str(found[0]))
    defined = set()
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            defined.add(node.name)
        elif isinstance(node, ast.Assign):
            defined.update(t.id for t in node.targets if isinstance(t, ast.Name))
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            defined.update((a.asname or a.name).split('.')[0] for a in node.names)
    assert function in defined, (
        f'entry point {name}: {found[0].relative_to(PACKAGE_DIR)} defines no {function}')


def test_launch_file_starts_installed_executables():
    tree = ast.parse(LAUNCH_FILE.read_text(encoding='utf-8'), filename=str(LAUNCH_FILE))
    constants = {node.targets[0].id: node.value.value for node in tree.body
                 if isinstance(node, ast.Assign) and isinstance(node.value, ast.Constant)
                 and isinstance(node.targets[0], ast.Name)}
    launched = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, 'id', None) == 'Node':
            kwargs = {kw.arg: kw.value for kw in node.keywords}
            package = kwargs['package']
            package = (constants[package.id] if isinstance(package, ast.Name)
                       else ast.literal_eval(package))
            launched[ast.literal_eval(kwargs['executable'])] = package
    assert set(launched) == LAUNCHED_EXECUTABLES
    assert set(launched.values()) == {'uav_priority_planner'}
    installed = {name for name, _, _ in CONSOLE_SCRIPTS}
    assert set(launched) <= installed, f'not in console_scripts: {set(launched) - installed}'


def test_package_xml_declares_what_the_launch_file_needs():
    package = parse_package(str(PACKAGE_DIR))
    exec_depends = {dep.name for dep in package.exec_depends}
    missing = sorted({'launch', 'launch_ros'} - exec_depends)
    assert not missing, (
        f'launch/bringup.launch.py imports {missing}: add <exec_depend> for each to '
        'package.xml so that rosdep installs them')

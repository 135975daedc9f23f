"""
The figure commands (``uav-planner figure NAME``) and paper/figures.py, at small sizes.

Each figure is drawn through the CLI or :mod:`paper.figures` and read back (pixel size, not
blank); the data behind the city and regions figures is checked against the plan and the
service regions. The small map is the ``small_map`` fixture of this folder's conftest.py.
"""

import ast
import pathlib
import re

import matplotlib.image
import numpy as np
import pytest

from uav_priority_planner import cli
from uav_priority_planner.paper import figures, options, scenes

#: Resolution of the test figures [pixels per inch] (small: fast).
DPI = 40


def _read_png(path, name):
    """Read a PNG back; check it has the figure's pixel size and is not blank."""
    assert path.stat().st_size > 0
    img = matplotlib.image.imread(str(path))
    w_px, h_px = figures.figure_size_px(name, DPI)
    assert img.shape[:2] == (h_px, w_px)
    rgb = img[..., :3]
    assert float(rgb.std()) > 0.01, 'the figure is blank'
    return img


def _figure(tmp_path, name, *args):
    out = tmp_path / f'{name}.png'
    rc = cli.main(['figure', name, '--dpi', str(DPI), '--out', str(out), *args])
    assert rc == 0
    return out


def test_parser_knows_every_figure():
    parser = cli._parser()
    sub = next(a for a in parser._actions if a.dest == 'command')
    name = next(a for a in sub.choices['figure']._actions if a.dest == 'name')
    assert tuple(name.choices) == options.FIGURES


def test_no_module_of_the_package_imports_the_cli():
    package = pathlib.Path(cli.__file__).resolve().parent
    importers = []
    for path in sorted(package.rglob('*.py')):
        parts = ['uav_priority_planner', *path.relative_to(package).with_suffix('').parts]
        for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'))):
            if isinstance(node, ast.ImportFrom):
                base = '.'.join(parts[:-node.level] + [node.module or ''] if node.level
                                else [node.module]).rstrip('.')
                names = [base] + [f'{base}.{a.name}' for a in node.names]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            else:
                continue
            if any(n == 'uav_priority_planner.cli' or n.startswith('uav_priority_planner.cli.')
                   for n in names):
                importers.append(str(path.relative_to(package)))
    assert importers == []


def test_make_figures_runs_each_figure_without_the_cli(tmp_path, capsys):
    assert figures.main(['--only', 'simplify_synthetic', '--dpi', str(DPI), '--out-dir',
                         str(tmp_path)]) == 0
    _read_png(tmp_path / 'simplify_synthetic.png', 'simplify')
    text = capsys.readouterr().out
    assert f'uav-planner figure simplify --map synthetic --dpi {DPI} --out ' in text
    assert 'simplify: cuboids 3150 -> ' in text


def test_city_on_helsinki(tmp_path, capsys):
    out = _figure(tmp_path, 'city', '--n-users', '4', '--iterations', '2', '--time-limit-s',
                  '5')
    _read_png(out, 'city')
    text = capsys.readouterr().out
    assert 'default: mission' in text and f'{figures.figure_size_px("city", DPI)[0]}x' in text


def test_city_plan_marks_stops_and_en_route(small_map, tmp_path):
    config = scenes.paper_config(None, {'planner.iterations': 2, 'planner.time_limit_s': 5.0})
    obstacle_map = scenes.load_figure_map(small_map, config)
    out = tmp_path / 'city.png'
    plan = figures.city_figure(obstacle_map, config, out, n_users=5, seed=1, dpi=DPI)
    _read_png(out, 'city')
    # The path through the stops alone takes the mission time, and en-route users are served
    # on it when the UAV passes.
    assert scenes.stops_only_time_s(plan) == pytest.approx(plan.mission_time_s, abs=1e-6)
    off_m, late_s = scenes.en_route_offsets(plan)
    assert off_m < 1e-6 and late_s < 1e-6


def test_regions_deterministic(small_map, tmp_path):
    a = _read_png(_figure(tmp_path / 'a', 'regions', '--map', small_map, '--n-users', '3',
                          '--seed', '2'), 'regions')
    b = _read_png(_figure(tmp_path / 'b', 'regions', '--map', small_map, '--n-users', '3',
                          '--seed', '2'), 'regions')
    c = _read_png(_figure(tmp_path / 'c', 'regions', '--map', small_map, '--n-users', '3',
                          '--seed', '3'), 'regions')
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_regions_data_match_service_region(small_map):
    config = scenes.paper_config()
    obstacle_map = scenes.load_figure_map(small_map, config)
    users, regions, altitude = figures.regions_data(obstacle_map, config, 3, 0)
    assert altitude == pytest.approx(obstacle_map.tallest_m() + 10.0)
    assert [r.user_id for r in regions] == [u.user_id for u in users]
    assert all(r.altitude_m == altitude for r in regions)


def test_tradeoff(small_map, tmp_path):
    out = _figure(tmp_path, 'tradeoff', '--map', small_map, '--n-users', '5', '--seeds', '2',
                  '--iterations', '10')
    _read_png(out, 'tradeoff')


def test_convergence(small_map, tmp_path):
    out = _figure(tmp_path, 'convergence', '--map', small_map, '--n-users', '4', '--seeds',
                  '2', '--time-limit-s', '0.3')
    _read_png(out, 'convergence')


def test_simplify(small_map, tmp_path, capsys):
    out = _figure(tmp_path, 'simplify', '--map', small_map, '--height-tolerance-m', '10')
    _read_png(out, 'simplify')
    before, after = map(int, re.search(r'cuboids (\d+) -> (\d+)', capsys.readouterr().out)
                        .groups())
    assert before == 120 and 0 < after < before


def test_bad_sizes_are_refused(small_map, tmp_path, capsys):
    rc = cli.main(['figure', 'regions', '--map', small_map, '--n-users', '0', '--out',
                   str(tmp_path / 'x.png')])
    assert rc == 2
    assert '--n-users must be >= 1' in capsys.readouterr().err
    assert not (tmp_path / 'x.png').exists()

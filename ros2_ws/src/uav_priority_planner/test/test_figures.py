"""The figure commands (``uav-planner figure NAME``) and the reproduction report, small sizes."""

import ast
import dataclasses
import pathlib
import re

import matplotlib.image
import numpy as np
import pytest

from uav_priority_planner import cli
from uav_priority_planner.core.config import LinkConfig, load_config
from uav_priority_planner.core.frames import GeodeticOrigin
from uav_priority_planner.core.maps import write_cuboid_json
from uav_priority_planner.core.plan import Plan, PlannedUser
from uav_priority_planner.core.synthetic import synthetic_downtown
from uav_priority_planner.paper import figures, options, reproduce, scenes

#: Resolution of the test figures [pixels per inch] (small: fast).
DPI = 40


@pytest.fixture(scope='module')
def small_map(tmp_path_factory):
    """Return a small downtown written as cuboid JSON: the map of a user's ``--map F``."""
    path = tmp_path_factory.mktemp('map') / 'small.cuboids.json'
    write_cuboid_json(synthetic_downtown(n_cuboids=120, extent_m=700.0, max_height_m=60.0,
                                         seed=3), path)
    return str(path)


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
    config = load_config(None, {'planner.iterations': 2, 'planner.time_limit_s': 5.0})
    obstacle_map = scenes.load_figure_map(small_map, config)
    out = tmp_path / 'city.png'
    plan = figures.city_figure(obstacle_map, config, out, n_users=5, seed=1, dpi=DPI)
    _read_png(out, 'city')
    # The path through the stops alone takes the mission time, and en-route users are served
    # on it when the UAV passes.
    assert scenes.stops_only_time_s(plan) == pytest.approx(plan.mission_time_s, abs=1e-6)
    off_m, late_s = scenes.en_route_offsets(plan)
    assert off_m < 1e-6 and late_s < 1e-6


def test_en_route_offsets_measure_a_detour():
    station = (0.0, 0.0, 10.0)
    users = (PlannedUser('a', 1.0, (100.0, 0.0, 0.0), 500.0, True, 22.0, (100.0, 0.0, 50.0)),
             PlannedUser('b', 0.1, (50.0, 5.0, 0.0), 300.0, True, 12.0, (50.0, 3.0, 50.0),
                         en_route=True))
    plan = Plan(GeodeticOrigin(60.0, 25.0), 50.0, 10.0, 1800.0, 2.0, station, LinkConfig(),
                (), users, 0.0, 48.0, True, 'x')
    path = scenes.stops_path_m(plan)
    assert np.allclose(path, [station, (0, 0, 50), (100, 0, 50), (0, 0, 50), station])
    assert scenes.stops_only_time_s(plan) == pytest.approx(28.0)
    off_m, late_s = scenes.en_route_offsets(plan)
    assert off_m == pytest.approx(3.0)
    # Passing (50, 0, 50) at 4 s climb + 5 s: served at 12 s is 3 s late.
    assert late_s == pytest.approx(3.0)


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
    config = load_config(None)
    obstacle_map = scenes.load_figure_map(small_map, config)
    users, regions, altitude = figures.regions_data(obstacle_map, config, 3, 0)
    assert altitude == pytest.approx(obstacle_map.tallest_m() + 10.0)
    assert [r.user_id for r in regions] == [u.user_id for u in users]
    assert all(r.altitude_m == altitude for r in regions)


def test_tradeoff(small_map, tmp_path):
    out = _figure(tmp_path, 'tradeoff', '--map', small_map, '--n-users', '5', '--seeds', '2',
                  '--iterations', '10')
    _read_png(out, 'tradeoff')


def test_tradeoff_data(small_map):
    config = load_config(None)
    obstacle_map = scenes.load_figure_map(small_map, config)
    data = scenes.tradeoff_data(obstacle_map, config, 5, (0, 1), ('alg6', 'default'),
                                {'alg6': 10, 'default': 2})
    for m in ('alg6', 'default'):
        assert data.mission_s[m].shape == (2, 3)
        assert np.all(data.mission_s[m] > 0)
        assert np.all(data.objective[m] > 0)
    assert [p.iw for p in data.plans] == list(scenes.TRADEOFF_IWS)
    assert {(p.method, p.seed) for p in data.plans} == {('alg6', 0)}
    first = data.plans[0]
    assert first.mission_time_s == data.mission_s['alg6'][0, 0]
    # The labels RN (en route) and HPN (stops) count what the runs reported.
    assert sum(u.en_route for u in first.users) == data.en_route['alg6'][0, 0]


def test_convergence(small_map, tmp_path):
    out = _figure(tmp_path, 'convergence', '--map', small_map, '--n-users', '4', '--seeds',
                  '2', '--time-limit-s', '0.3')
    _read_png(out, 'convergence')


def test_convergence_traces(small_map):
    config = load_config(None)
    obstacle_map = scenes.load_figure_map(small_map, config)
    data = scenes.convergence_data(obstacle_map, config, 4, (0, 1), ('alg5', 'default'),
                                   0.3)
    ref = data.best_known()
    for m in data.methods:
        for i, trace in enumerate(data.traces[m]):
            assert len(trace) > 0
            assert np.all(np.diff(trace[:, 1]) < 0), 'a trace records improvements only'
            assert np.all(trace[:, 0] <= data.elapsed_s[m][i] + 1e-6)
            assert trace[-1, 1] == pytest.approx(data.final_objective[m][i])
        ratio = data.ratio_at(m, np.array([1e-9, data.budget_s]))
        assert np.all(np.isinf(ratio[:, 0]))
        assert np.all(ratio[:, 1] >= 1.0 - 1e-12)
    assert np.all(ref > 0)


def test_simplify(small_map, tmp_path, capsys):
    out = _figure(tmp_path, 'simplify', '--map', small_map, '--height-tolerance-m', '10')
    _read_png(out, 'simplify')
    before, after = map(int, re.search(r'cuboids (\d+) -> (\d+)', capsys.readouterr().out)
                        .groups())
    assert before == 120 and 0 < after < before


def test_synthetic_map_keyword():
    config = load_config(None)
    m = scenes.load_figure_map(scenes.SYNTHETIC, config)
    assert len(m.cuboids) == 3150
    assert scenes.map_label(m) == 'synthetic downtown'


def test_bad_sizes_are_refused(small_map, tmp_path, capsys):
    rc = cli.main(['figure', 'regions', '--map', small_map, '--n-users', '0', '--out',
                   str(tmp_path / 'x.png')])
    assert rc == 2
    assert '--n-users must be >= 1' in capsys.readouterr().err
    assert not (tmp_path / 'x.png').exists()


def test_quartiles_treat_inf_as_largest():
    med, lo, hi = scenes.quartiles(np.array([[1.0, np.inf], [3.0, np.inf], [np.inf, 2.0]]))
    assert med[0] == 3.0 and np.isinf(med[1])
    assert lo[0] == 2.0 and hi[0] == np.inf


def test_reproduce_quick(tmp_path):
    out = tmp_path / 'docs' / 'reproduction.md'
    fig_dir = tmp_path / 'docs' / 'figures'
    assert reproduce.main(['--quick', '--out', str(out), '--figures-dir', str(fig_dir)]) == 0
    text = out.read_text()
    summary = text.split('## Summary', 1)[1].split('##', 1)[0]
    rows = [line for line in summary.splitlines() if re.match(r'\| [123] \|', line)]
    assert [r.split('|')[1].strip() for r in rows] == ['1', '2', '3']
    for row, words in zip(rows, ('I_w', 'Alg. 5', 'en route')):
        cells = [c.strip() for c in row.strip('|').split('|')]
        assert len(cells) == 5 and words in cells[1]
        assert re.search(r'\d', cells[2]), 'the measured cell holds numbers'
        assert cells[4] in ('reproduced', 'partly reproduced', 'not reproduced', 'not observed')
    for stem in ('tradeoff_synthetic', 'convergence_synthetic', 'en_route_synthetic'):
        png = fig_dir / f'reproduction_{stem}.png'
        assert png.stat().st_size > 0
        assert f'(figures/reproduction_{stem}.png)' in text
    assert 'Where we differ and why' in text
    assert 'seeds 2000, 2001' in text


def test_reproduce_report_numbers_come_from_the_runs(tmp_path):
    settings = dataclasses.replace(reproduce.QUICK, tradeoff_seeds=(2000,),
                                   convergence_seeds=(1000,), en_route_seeds=(3000,))
    res = reproduce.run_all(settings, tmp_path)
    text = reproduce.render_report(res, tmp_path / 'r.md', 1.0)
    med = res.tradeoff['synthetic'].median_s('alg6')
    assert ' / '.join(f'{v:.0f}' for v in med) + ' s' in text
    run = res.en_route['synthetic'][0]
    assert f'{run.alg6_mission_s:.1f} s' in text
    assert abs(run.alg6_added_s) < 1e-6


class _Tty:
    """A stream that claims to be a terminal."""

    def __init__(self, tty):
        self.tty = tty

    def isatty(self):
        return self.tty

    def write(self, text):
        return len(text)

    def flush(self):
        pass


@pytest.mark.parametrize('stdout_tty,ci,shown', [(True, None, True), (False, None, False),
                                                 (True, '1', False)])
def test_progress_bar_only_on_a_terminal_outside_ci(monkeypatch, stdout_tty, ci, shown):
    monkeypatch.setattr('sys.stdout', _Tty(stdout_tty))
    monkeypatch.setattr('sys.stderr', _Tty(True))
    if ci is None:
        monkeypatch.delenv('CI', raising=False)
    else:
        monkeypatch.setenv('CI', ci)
    assert scenes.progress_enabled() is shown
    with scenes.progress_bar(3, 'x') as bar:
        bar.update(3)
        assert bar.disable is (not shown)

"""
paper/scenes.py: the figures' maps, runs and statistics, on a small map and few seeds.

The maps a figure loads, the trade-off and convergence runs, the stops-only path and the
en-route offsets of a plan (by hand), quartiles with unsolved runs, and the progress bar.
"""

import numpy as np
import pytest

from uav_priority_planner.core.config import LinkConfig, load_config
from uav_priority_planner.core.frames import GeodeticOrigin
from uav_priority_planner.core.plan import Plan, PlannedUser
from uav_priority_planner.paper import scenes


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


def test_synthetic_map_keyword():
    config = load_config(None)
    m = scenes.load_figure_map(scenes.SYNTHETIC, config)
    assert len(m.cuboids) == 3150
    assert scenes.map_label(m) == 'synthetic downtown'


def test_quartiles_treat_inf_as_largest():
    med, lo, hi = scenes.quartiles(np.array([[1.0, np.inf], [3.0, np.inf], [np.inf, 2.0]]))
    assert med[0] == 3.0 and np.isinf(med[1])
    assert lo[0] == 2.0 and hi[0] == np.inf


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

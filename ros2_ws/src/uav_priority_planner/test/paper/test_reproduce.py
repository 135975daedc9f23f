"""paper/reproduce.py: the reproduction report on the quick settings, its numbers from the runs."""

import dataclasses
import re

from city_data import ABU_DHABI_MISSING, abu_dhabi_path
import pytest
from uav_priority_planner.paper import reproduce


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
    (ours,) = [line for line in summary.splitlines() if line.startswith('| 4 |')]
    assert '## 4. Beyond the paper' in text
    assert ours.strip('|').split('|')[4].strip() in ('shown', 'not shown', 'not run')


def test_reproduce_ceiling_row_on_abu_dhabi(tmp_path):
    path = abu_dhabi_path()
    if path is None:
        pytest.skip(ABU_DHABI_MISSING)
    rows = reproduce.measure_ceiling(path, reproduce.QUICK)
    above, under = rows['tallest + 10 m'], rows['among the buildings under 120 m']
    # 381 m tower + 10 m: above the 120 m airspace, so not legal there; under it: legal.
    assert above['altitude_m'] == 391.0 and not above['legal']
    assert 'above the ceiling 120 m' in above['why']
    assert under['altitude_m'] == 120.0 and under['legal']
    assert under['served'] == under['n'] == reproduce.QUICK.ceiling_users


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

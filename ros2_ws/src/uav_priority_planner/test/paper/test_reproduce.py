"""paper/reproduce.py: the reproduction report on the quick settings, its numbers from the runs."""

import dataclasses
import re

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

"""The README states facts that the code can check: keep them true."""

import math
import pathlib
import re

from uav_priority_planner.core.config import default_config_yaml
from uav_priority_planner.core.config import LinkConfig
from uav_priority_planner.core.link import d_max_m

README = (pathlib.Path(__file__).resolve().parents[1] / 'README.md').read_text()


def test_readme_lists_the_config_defaults_verbatim():
    assert default_config_yaml() in README


def test_readme_d_max_table_matches_the_link_budget():
    rows = re.findall(r'^\| (0\.1|0\.5|1\.0) \| ([\d.]+) m \| ([\d.]+) m \| ([\d.]+) m \|$',
                      README, flags=re.M)
    assert len(rows) == 3
    for w, d, r80, r260 in rows:
        d_max = d_max_m(float(w), LinkConfig())
        assert float(d) == round(d_max, 1)
        assert float(r80) == round(math.sqrt(d_max ** 2 - 80 ** 2), 1)
        assert float(r260) == round(math.sqrt(d_max ** 2 - 260 ** 2), 1)


def test_readme_names_the_two_commands_and_ci_runs_make_test():
    assert 'make demo' in README and 'make test' in README
    ci = (pathlib.Path(__file__).resolve().parents[1] / '.ci' / 'run').read_text()
    assert re.search(r'^make test$', ci, flags=re.M)

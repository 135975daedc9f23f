"""Config: the shipped default.yaml is the defaults; bad keys and values are named."""

import pathlib

import pytest

from uav_priority_planner.core.config import Config, default_config_yaml, load_config
from uav_priority_planner.core.errors import ConfigError

SHIPPED = pathlib.Path(__file__).resolve().parents[1] / 'config' / 'default.yaml'


def test_shipped_default_yaml_is_the_defaults():
    assert SHIPPED.read_text() == default_config_yaml()
    assert load_config(SHIPPED) == Config()


def test_overrides_apply_and_none_is_ignored(tmp_path):
    f = tmp_path / 'c.yaml'
    f.write_text('uav:\n  speed_mps: 3.0\nplanner:\n  iw: 4\n')
    cfg = load_config(f, {'planner.seed': 7, 'planner.iw': None})
    assert (cfg.uav.speed_mps, cfg.planner.iw, cfg.planner.seed) == (3.0, 4.0, 7)


@pytest.mark.parametrize('text,match', [
    ('uav:\n  speed: 3\n', "unknown config key 'uav.speed'"),
    ('uav:\n  speed_mps: -3\n', 'uav.speed_mps must be > 0'),
    ('planner:\n  method: magic\n', 'planner.method must be one of'),
    ('station:\n  lat_deg: 60\n', 'station: give lat_deg with lon_deg'),
    ('link:\n  bandwidth_hz: abc\n', 'link.bandwidth_hz must be a number'),
    ('- a list\n', 'top level must be a mapping'),
    ('uav: [1\n', 'not valid YAML'),
])
def test_bad_config_is_named(tmp_path, text, match):
    f = tmp_path / 'bad.yaml'
    f.write_text(text)
    with pytest.raises(ConfigError, match=match):
        load_config(f)


def test_missing_config_file_is_named(tmp_path):
    with pytest.raises(ConfigError, match='nope.yaml'):
        load_config(tmp_path / 'nope.yaml')

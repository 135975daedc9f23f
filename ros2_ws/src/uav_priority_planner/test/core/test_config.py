"""Config: the shipped default.yaml is the defaults; bad keys and values are named."""

import pathlib

import numpy as np
import pytest

from uav_priority_planner.core.config import (Config, default_config_yaml, load_config,
                                              PlannerConfig, UavConfig)
from uav_priority_planner.core.errors import ConfigError

SHIPPED = pathlib.Path(__file__).resolve().parents[2] / 'config' / 'default.yaml'


def test_shipped_default_yaml_is_the_defaults():
    assert SHIPPED.read_text() == default_config_yaml()
    assert load_config(SHIPPED) == Config()


def test_fields_are_checked_as_validate_does():
    # numpy scalars are numbers (stored as Python values); a bool is no number, nor an int.
    config = PlannerConfig(seed=np.int64(3), iw=np.float32(2.5), en_route=np.bool_(False))
    assert (config.seed, config.iw, config.en_route) == (3, 2.5, False)
    assert (type(config.seed), type(config.iw), type(config.en_route)) == (int, float, bool)
    with pytest.raises(ConfigError, match=r'^iterations must be an integer in \[1, 10000000\], '
                                          r'got True$'):
        PlannerConfig(iterations=True)
    with pytest.raises(ConfigError, match=r'^en_route must be true or false, got 1$'):
        PlannerConfig(en_route=1)
    with pytest.raises(ConfigError, match=r'^t_max_s must be a finite number > 0 s, got inf$'):
        UavConfig(t_max_s=float('inf'))
    with pytest.raises(ConfigError, match=r"^method must be one of 'default', 'alg6', 'alg5', "
                                          r"'ga', 'exact', got 'fast'$"):
        PlannerConfig(method='fast')


def test_overrides_apply_and_none_is_ignored(tmp_path):
    f = tmp_path / 'c.yaml'
    f.write_text('uav:\n  speed_mps: 3.0\nplanner:\n  iw: 4\n')
    cfg = load_config(f, {'planner.seed': 7, 'planner.iw': None})
    assert (cfg.uav.speed_mps, cfg.planner.iw, cfg.planner.seed) == (3.0, 4.0, 7)


@pytest.mark.parametrize('text,match', [
    ('uav:\n  speed: 3\n', "unknown config key 'uav.speed'"),
    ('uav:\n  speed_mps: -3\n',
     r'uav.speed_mps must be a finite number in \(0, 100\] m/s, got -3'),
    ('planner:\n  method: magic\n', 'planner.method must be one of'),
    ('station:\n  lat_deg: 60\n', 'station: give lat_deg with lon_deg'),
    ('link:\n  bandwidth_hz: abc\n',
     "link.bandwidth_hz must be a finite number > 0 Hz, got 'abc'"),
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

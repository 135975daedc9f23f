"""Link budget: d_max(w) against a numeric root of the BER, hand figures, and monotonicity."""

import dataclasses
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from uav_priority_planner.core.config import LinkConfig
from uav_priority_planner.core.errors import InvalidInputError
from uav_priority_planner.core.link import (ber_at_distance, d_max_m, required_ber,
                                            snr_at_distance)

LINK = LinkConfig()


def test_d_max_decreases_with_priority():
    w = np.linspace(1e-6, 1.0, 2001)
    d = d_max_m(w, LINK)
    assert np.all(np.diff(d) < 0.0)


@pytest.mark.parametrize('w', [1e-6, 0.1, 0.5, 0.9, 1.0])
def test_d_max_is_the_root_of_ber_equals_required(w):
    target = float(required_ber(w, LINK))
    root = brentq(lambda d: float(ber_at_distance(d, LINK)) - target, 1.0, 1e5, xtol=1e-12)
    assert d_max_m(w, LINK) == pytest.approx(root, rel=1e-9)


def test_hand_computed_link_budget():
    # Pt 10 dBm + 15.03 + 7.03 dBi; noise -174 dBm/Hz + 60 dB (1 MHz) + 10 dB NF = -104 dBm
    # (kT at 290 K is -173.98 dBm/Hz). At w -> 0, BER 1e-3 needs SNR = Qinv(1e-3)^2/2.
    k_t_dbm = 10 * math.log10(1.380649e-23 * 290 * 1e3)
    noise_dbm = k_t_dbm + 60 + 10
    snr_db = 10 * math.log10(3.090232306 ** 2 / 2)
    budget_db = 10 + 15.03 + 7.03 - noise_dbm - snr_db
    fspl_1m_db = 20 * math.log10(4 * math.pi * 140e9 / 299792458.0)
    # Free space only: 20 log10(d) = budget - fspl(1 m).
    free = dataclasses.replace(LINK, absorption_db_per_km=0.0)
    d_free = 10 ** ((budget_db - fspl_1m_db) / 20)
    assert d_max_m(1e-9, free) == pytest.approx(d_free, rel=1e-6)
    assert d_free == pytest.approx(494.1, abs=0.2)
    # With 0.9 dB/km: 20 log10(d) + 0.0009 d = budget - fspl(1 m).
    d_abs = brentq(lambda d: 20 * math.log10(d) + 0.9e-3 * d - (budget_db - fspl_1m_db), 1, 1e4)
    assert d_max_m(1e-9, LINK) == pytest.approx(d_abs, rel=1e-6)


def test_cross_check_figures_of_the_design():
    # About 470 m at BER 1e-3 and about 310 m at 1e-6 (the geometry issue's figures).
    assert d_max_m(1e-9, LINK) == pytest.approx(470, abs=5)
    assert d_max_m(1.0, LINK) == pytest.approx(310, abs=5)
    # At 10 GHz bandwidth it is a few metres.
    assert d_max_m(1.0, dataclasses.replace(LINK, bandwidth_hz=10e9)) < 5.0
    # Every priority has a non-empty disk at the paper's 260 m altitude.
    assert d_max_m(1.0, LINK) > 260.0


def test_required_ber_interpolates_log_linearly():
    assert required_ber(1.0, LINK) == pytest.approx(1e-6)
    assert required_ber(0.5, LINK) == pytest.approx(math.sqrt(1e-3 * 1e-6))
    free = dataclasses.replace(LINK, absorption_db_per_km=0.0)
    # Free space: SNR falls as 1/d^2.
    assert snr_at_distance(100.0, free) == pytest.approx(4 * snr_at_distance(200.0, free),
                                                         rel=1e-12)


@pytest.mark.parametrize('w', [0.0, -0.1, 1.5, math.nan, math.inf])
def test_bad_priority_raises(w):
    with pytest.raises(InvalidInputError, match='priority w'):
        d_max_m(w, LINK)


def test_bad_link_parameters_raise():
    with pytest.raises(InvalidInputError, match='bandwidth_hz'):
        LinkConfig(bandwidth_hz=-1.0)
    with pytest.raises(InvalidInputError, match='ber_highest_priority'):
        LinkConfig(ber_highest_priority=1e-2, ber_lowest_priority=1e-3)

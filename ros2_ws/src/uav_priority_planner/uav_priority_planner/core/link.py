"""
THz link budget and the per-priority service distance d_max(w) (the paper's Section III-B).

Received SNR at distance d:
    SNR(d) = Pt * Gu * Gg / (FSPL(d) * A(d) * k T B F),
with free-space loss FSPL(d) = (4 pi d f / c)^2 and molecular absorption A(d) = 10^(a d / 10)
(a in dB/m). BER = Q(sqrt(2 SNR)) (the paper's eq. ber). The BER a user of priority w needs
interpolates log-linearly from ``ber_lowest_priority`` (w -> 0) to ``ber_highest_priority``
(w = 1): higher priority, lower BER, shorter d_max(w). d_max solves SNR(d) = SNR_req exactly,
in closed form with the Lambert W function.
"""

import math

import numpy as np
from scipy.special import erfc, lambertw, ndtri

from .config import LinkConfig
from .constants import SPEED_OF_LIGHT_MPS
from .validate import finite_array


def _check_w(w) -> np.ndarray:
    """Return priorities (a scalar or an array) as floats, checked: finite, in (0, 1]."""
    return finite_array(w, 'priority w', None, lo=0.0, hi=1.0, lo_open=True)


def required_ber(w, link: LinkConfig):
    """
    Return the BER that a user of priority ``w`` requires.

    ln BER(w) = (1 - w) ln BER_lowest + w ln BER_highest. (The seed paper's eq. ber_wi swaps
    the two thresholds' labels; its text and Section V say w = 1 gets the lower BER, which is
    what this follows.)

    Parameters
    ----------
    w
        Priority in (0, 1], scalar or array.
    link
        Link parameters.

    """
    arr = _check_w(w)
    return np.exp((1.0 - arr) * math.log(link.ber_lowest_priority)
                  + arr * math.log(link.ber_highest_priority))


def snr_at_distance(d_m, link: LinkConfig):
    """
    Return the linear SNR at UAV-user distance ``d_m`` [m] (> 0).

    Parameters
    ----------
    d_m
        Distance [m], scalar or array, > 0.
    link
        Link parameters.

    """
    d = finite_array(d_m, 'distance d_m', None, lo=0.0, lo_open=True, unit='m')
    gain_db = link.uav_antenna_gain_dbi + link.user_antenna_gain_dbi
    fspl = (4.0 * math.pi * d * link.carrier_frequency_hz / SPEED_OF_LIGHT_MPS) ** 2
    absorption = 10.0 ** (link.absorption_db_per_km * d / 1e4)
    return link.tx_power_w * 10.0 ** (gain_db / 10.0) / (fspl * absorption * link.noise_power_w())


def ber_at_distance(d_m, link: LinkConfig):
    """Return BER = Q(sqrt(2 SNR(d))) at distance ``d_m`` [m]."""
    return 0.5 * erfc(np.sqrt(snr_at_distance(d_m, link)))


def d_max_m(w, link: LinkConfig):
    """
    Return the largest UAV-user distance at which a user of priority ``w`` still meets its BER.

    Solves Q(sqrt(2 SNR(d))) = BER(w) exactly: SNR_req = Qinv(BER)^2 / 2, and
    K / (d^2 e^(b d)) = SNR_req with b = a ln(10) / 10, K = Pt G / ((4 pi f / c)^2 N),
    whose root is d = (2 / b) W(b sqrt(K / SNR_req) / 2) (d = sqrt(K / SNR_req) when b = 0).

    Parameters
    ----------
    w
        Priority in (0, 1], scalar or array; higher means a stricter BER.
    link
        Link parameters.

    Returns
    -------
    float or ndarray
        d_max [m], decreasing in w.

    Raises
    ------
    InvalidInputError
        If w is not finite or not in (0, 1].

    """
    ber = required_ber(w, link)
    q_inv = -ndtri(ber)
    snr_req = q_inv ** 2 / 2.0
    gain_db = link.uav_antenna_gain_dbi + link.user_antenna_gain_dbi
    k = (link.tx_power_w * 10.0 ** (gain_db / 10.0)
         / ((4.0 * math.pi * link.carrier_frequency_hz / SPEED_OF_LIGHT_MPS) ** 2
            * link.noise_power_w()))
    d_free = np.sqrt(k / snr_req)
    b = link.absorption_db_per_km / 1e3 * math.log(10.0) / 10.0
    if b == 0.0:
        d = d_free
    else:
        d = (2.0 / b) * np.real(lambertw(b * d_free / 2.0))
    return float(d) if np.ndim(d) == 0 else d

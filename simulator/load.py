"""Fluctuating propeller load on the driven shaft (paper Eq. (22)).

``T_load(t) = sum_k A_k sin(k 2 pi f_driven t)`` with ``f_driven = f Np/Ng``.
The paper uses k = 1, 2, 3; the harmonics are configurable because the rig's
water tank excites 6, 8 and 10 x f_driven (paper Section 4.2). Only the
varying part of the load enters the model (the mean is the driving torque).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from simulator.parameters import LoadParameters

__all__ = ["load_amplitudes", "load_torque", "propeller_torque_nm"]


def load_amplitudes(load: LoadParameters, crank_hz: float) -> NDArray[np.float64]:
    """Amplitudes A_k at crank speed ``crank_hz`` (Hz), N m.

    With ``amplitudes_scale_with_speed_squared`` the amplitudes given at
    ``reference_crank_hz`` grow with the square of speed, as the torque of a
    propeller does.
    """
    a = np.asarray(load.amplitudes, float)
    if load.amplitudes_scale_with_speed_squared:
        a = a * (crank_hz / load.reference_crank_hz) ** 2
    return a


def load_torque(time_s: ArrayLike, crank_hz: float, load: LoadParameters, ratio: float) -> NDArray[np.float64]:
    """Propeller torque fluctuation at times ``time_s`` (s), N m.

    Parameters
    ----------
    time_s : array_like
        Time, s.
    crank_hz : float
        Crankshaft rotating frequency f, Hz.
    load : LoadParameters
        Harmonic orders k and amplitudes A_k.
    ratio : float
        f_driven / f = Np / Ng.
    """
    t = np.asarray(time_s, float)
    w_d = 2.0 * math.pi * crank_hz * ratio
    out = np.zeros_like(t)
    for k, a in zip(load.harmonics, load_amplitudes(load, crank_hz), strict=True):
        out += a * np.sin(k * w_d * t)
    return out


def propeller_torque_nm(load: LoadParameters, crank_hz: float, rated_torque_nm: float) -> float:
    """Mean propeller torque at the driven shaft at crank speed ``crank_hz`` (Hz), N m: ``T = c n^2``.

    ``c = T_rated / n_rated^2`` from the rated point (``load.rated_crank_hz`` and
    ``rated_torque_nm``, the driven shaft's torque there), so the torque falls
    with the square of speed below the rated point.

    Examples
    --------
    >>> from simulator.parameters import LoadParameters
    >>> propeller_torque_nm(LoadParameters(rated_crank_hz=60.0), 30.0, 400.0)
    100.0
    """
    return float(rated_torque_nm * (crank_hz / load.rated_crank_hz) ** 2)

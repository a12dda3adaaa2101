"""Truth for cylinder naming: the instants of cylinder 1's TDCs in a simulated run.

Read off the run's own crank angle, not from the code under test: the simulator's
convention (``simulator/cylinder.py``) puts cylinder 1's firing TDC at crank angle 0
mod 4 pi, its gas-exchange TDC 2 pi later (the static twist shifts both from the
nominal rotation, so the angle is read, not assumed).
"""

from __future__ import annotations

import math

import numpy as np

from simulator.response import Response


def cylinder1_tdcs(run: Response, *, after_s: float = 1.0) -> tuple[float, float]:
    """The first firing TDC of cylinder 1 after ``after_s`` and the gas-exchange TDC after it, s."""
    theta, t = run.absolute_angle("cylinder1"), run.time_s
    k = math.ceil(np.interp(after_s, t, theta) / (4 * math.pi))
    firing, exchange = (float(np.interp(4 * math.pi * k + off, theta, t)) for off in (0.0, 2 * math.pi))
    return firing, exchange

"""The elastic mesh force of a simulated response, with the tooth contact state of the backlash.

Kept apart from :mod:`simulator.machine` (which builds the kernel's inputs and is imported by
:mod:`simulator.response`) because it reads a finished :class:`~simulator.response.Response`.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from simulator.assembly import GEAR, PINION, DrivetrainModel
from simulator.imperfections import Imperfections
from simulator.response import Response

__all__ = ["mesh_force_n"]


def mesh_force_n(model: DrivetrainModel, response: Response) -> NDArray[np.float64]:
    """Elastic mesh force along the line of action over a response, N (positive on the drive flank).

    ``Km(t) (delta - b)`` on the drive flank, 0 inside the backlash, ``Km(t) (delta + b)``
    on the coast flank, with ``delta = Rp phi_p + Rg phi_g - TE``; the linear mesh
    (no backlash) gives ``Km(t) delta`` throughout.
    """
    cond = response.condition
    imp = Imperfections.from_dict(cond.get("imperfections"))
    t = response.time_s + response.t0_s
    omega = 2.0 * math.pi * response.speed_hz
    phi = response.phi
    km = model.mesh.at(model.mesh_phase(omega * t + phi[:, PINION]) % 1.0)
    te = (imp.pinion_te_um * 1e-6 * np.sin(omega * t + phi[:, PINION] + math.radians(imp.pinion_te_phase_deg))
          + imp.gear_te_um * 1e-6 * np.sin(omega * model.ratio * t - phi[:, GEAR]
                                           + math.radians(imp.gear_te_phase_deg)))
    delta = model.rp * phi[:, PINION] + model.rg * phi[:, GEAR] - te
    b = 0.5 * imp.backlash_um * 1e-6
    if b == 0.0:
        return np.asarray(km * delta, dtype=np.float64)
    state = np.where(delta > b, 1, np.where(delta < -b, -1, 0))
    return np.asarray(km * (delta - state * b) * (state != 0), dtype=np.float64)

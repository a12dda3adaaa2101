"""Constants of the sensor-synthesis kernel's arguments, shared without importing numba.

The kernel (:mod:`simulator._encoder_kernel`, numba), its caller
(:mod:`simulator.encoder`) and the ahead-of-time build (:mod:`simulator._aot`)
read the sensor kinds here, so that the caller learns them without importing
the kernel's module (and numba with it). Numba freezes them into the kernel.
"""

from __future__ import annotations

__all__ = ["MAGNETIC", "PHOTOELECTRIC"]

#: Sensor kinds of :func:`simulator._encoder_kernel.sensor_volts`.
PHOTOELECTRIC = 0
MAGNETIC = 1

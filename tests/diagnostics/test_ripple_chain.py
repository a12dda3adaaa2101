"""The ripple index through the sensor chain: encoder synthesis → extraction → features.

The shaft angle is the integral of a known IAS (tests/diagnostics/_signals.py:
smooth multi-tone waveform, optionally with bursts on its true extrema); the
voltage trace comes from :func:`simulator.encoder.synthesize_trace` at
102.4 kHz and is read back by :func:`diagnostics.extract.extract`. Truth: the
same waveform analysed directly (the IAS the encoder should reproduce, within
its harmonic limit). Skipped until the extraction chain is present.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

extract_mod = pytest.importorskip("diagnostics.extract")
encoder = pytest.importorskip("simulator.encoder")
readers = pytest.importorskip("diagnostics.readers")
sensors = pytest.importorskip("diagnostics.sensors")

from diagnostics.features import Features, features_from_extraction  # noqa: E402
from diagnostics.ripple import RippleMeasures, ripple_measures  # noqa: E402
from tests.diagnostics import _signals as S  # noqa: E402

FS = 102400.0
RATIO = {"driven-encoder": 47.0 / 22.0, "flywheel-pickup": 1.0}
BURST = 0.04 * S.SMOOTH_RMS
# bursts inside each sensor's ripple band (from 7 crank orders): the flywheel
# pickup's IAS is at full gain to N/4 = 21.5 orders; the driven encoder's only to
# 7.0, its anti-aliasing filter then falling to zero at 10.1 orders
SHAPE = {"flywheel-pickup": (9.8, 0.5), "driven-encoder": (8.2, 0.6)}


def _chain(sensor: str, crank_hz: float, burst: float,
           duration_s: float = 12.0) -> tuple[Features, RippleMeasures]:
    order, half = SHAPE[sensor]
    fa = 10_000.0
    fl = S.ias(crank_hz, fa, duration_s, burst_deg_s=burst, burst_half_rev=half,
               burst_order=order) - 360.0 * crank_hz * S.GEAR
    shaft = 360.0 * crank_hz / RATIO[sensor] + fl
    t = np.arange(fl.size) / fa
    angle = np.deg2rad(np.concatenate([[0.0], np.cumsum(0.5 * (shaft[1:] + shaft[:-1]) / fa)]))
    volts = encoder.synthesize_trace(t, angle, sensor, sample_rate_hz=FS)
    ex = extract_mod.extract(readers.Trace(volts, FS), sensors.sensor_config(sensor))
    direct = ripple_measures(fl, fa, crank_hz, max_hz=ex.quality.harmonic_limit_hz)
    return features_from_extraction(ex), direct


@pytest.mark.parametrize("sensor", ["flywheel-pickup", "driven-encoder"])
def test_chain_separates_and_keeps_speed_invariance(sensor: str) -> None:
    healthy, _ = _chain(sensor, 20.0, 0.0)
    cracked, _ = _chain(sensor, 20.0, BURST)
    faster, _ = _chain(sensor, 36.0, BURST)
    assert abs(healthy.ripple_index) < 0.1 * cracked.ripple_index
    # the extraction's filter is in cycles per pulse, i.e. in orders: same index
    assert_allclose(faster.ripple_index, cracked.ripple_index, rtol=0.03)


def test_flywheel_chain_reads_the_true_ripple() -> None:
    # within the pickup's full-gain band the extracted IAS gives the index of the truth
    cracked, direct = _chain("flywheel-pickup", 20.0, BURST)
    assert_allclose(cracked.ripple_index, direct.index, rtol=0.03)

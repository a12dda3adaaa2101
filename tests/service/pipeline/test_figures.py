"""The report's figures: the waveform's extrema are the library's, the wander is the extraction's.

Truths independent of the figure code: a peak of the drawn smooth waveform is a
local maximum of it (a trough a minimum); the speed row's wander is the
extraction's own :class:`diagnostics.SpeedStatistics` range; the drawn window
spans the asked number of engine cycles (two crank revolutions each) and starts
8 revolutions in, where the extremum search starts; each component sits at its
crank order (k for ``k x``, n Np/Ng for ``n fd``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.testing import assert_allclose

from service.pipeline.analysis import SensorSpec
from service.pipeline.figures import report_figures

TRACE = Path(__file__).parents[2] / "golden" / "misfire-30hz.wav"


def test_waveform_speed_and_components() -> None:
    spec = SensorSpec.of_preset("driven-encoder")
    fig = report_figures(TRACE, spec=spec, cycles=4)
    crank = fig["crank_hz"]
    wave = fig["waveform"]
    t = np.asarray(wave["time_s"])
    smooth = np.asarray(wave["smooth_deg_s"])
    rate = 1.0 / float(np.median(np.diff(t)))
    # four engine cycles = eight crank revolutions, starting 8 revolutions into the record
    assert_allclose(t[-1] - t[0], 8.0 / crank, rtol=0.01)
    assert_allclose(t[0] - 0.0, 8.0 / crank, atol=2.0 / rate + 0.05)
    assert wave["peaks"] and wave["troughs"]
    for pairs, sign in ((wave["peaks"], 1.0), (wave["troughs"], -1.0)):
        for when, value in pairs:
            i = int(np.argmin(np.abs(t - when)))
            assert value == smooth[i]
            assert sign * smooth[i] >= sign * smooth[max(i - 1, 0)] and sign * smooth[i] >= sign * smooth[i + 1]
    stats = fig["speed_statistics"]
    assert fig["speed"]["wander_percent"] == 100.0 * stats["range"]
    ratio = 22 / 47
    orders = {c["label"]: c["order"] for c in fig["components"]}
    assert orders["0.5x"] == 0.5 and orders["5x"] == 5.0
    assert_allclose(orders["5fd"], 5 * ratio, rtol=1e-12)

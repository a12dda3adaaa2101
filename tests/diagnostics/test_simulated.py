"""The extraction chain on the simulator's own traces, against its phi-dot.

The simulator integrates the drivetrain (normal condition, 20 Hz, ``paper``
parameters); its absolute flywheel and driven-shaft angles are turned into
sensor voltages by :mod:`simulator.encoder` and extracted. Truth: the
components of the simulator's IAS fluctuation (its phi-dot, 10 kHz), read with
the same spectral reader. Record: 6 s (the targets are stated for 40 s; with
the same 0.02 V noise the floor is sqrt(40/6) ~ 2.6x higher).
"""

from __future__ import annotations

import numpy as np
import pytest

from diagnostics import Trace, extract, read_components, sensor_config

simulator_response = pytest.importorskip("simulator.response")
presets = pytest.importorskip("simulator.presets")

from simulator.encoder import synthesize_trace  # noqa: E402

SPEED_HZ = 20.0


@pytest.fixture(scope="module")
def response():
    params = presets.load_parameter_set("paper")
    return simulator_response.simulate(
        params, simulator_response.Condition(speed_hz=SPEED_HZ), duration_s=6.0
    )


@pytest.mark.parametrize(
    ("node", "sensor"), [("driven", "driven-encoder"), ("flywheel", "flywheel-pickup")]
)
def test_components_match_the_simulated_speed(response, node, sensor):
    t = response.time_s + response.t0_s
    volts = synthesize_trace(t, response.absolute_angle(node), sensor, noise_v=0.02, seed=3)
    result = extract(Trace(volts, 102400.0), sensor_config(sensor))
    truth = read_components(response.ias_deg_s(node), response.sample_rate_hz, SPEED_HZ)
    # mean speed of the record: whole revolutions of a fluctuating shaft over 6 s
    assert abs(result.crank_hz / SPEED_HZ - 1) < 2e-4
    for label, true in truth.items():
        got = result.components[label]
        if true >= 10:
            assert abs(got / true - 1) < 0.01, (label, got, true)
        elif true >= 2:
            assert abs(got / true - 1) < 0.05, (label, got, true)
        else:
            assert abs(got - true) < 0.2, (label, got, true)
    # the fluctuation in time, not only its spectrum: no gain or delay error
    # trace sample 0 is at t[0]: the extraction's clock starts there
    sim = np.interp(result.ias_time_s + t[0], t, response.ias_deg_s(node))
    ours = result.ias_fluctuation_deg_s
    gain = np.dot(ours - ours.mean(), sim - sim.mean()) / np.dot(sim - sim.mean(), sim - sim.mean())
    assert abs(gain - 1) < 2e-3

"""The typed seam (service.pipeline.analysis) and the CLI's command registry.

Truth: a driven-shaft encoder trace synthesised from a closed-form steady rotation
(tests/diagnostics/signals.py), so the shaft speed is known exactly and the crank
speed is that times the sensor's crank ratio, whichever side of 1 it lies on.
"""

from __future__ import annotations

from pathlib import Path

import click
import numpy as np
import pytest
from numpy.testing import assert_allclose

from diagnostics.components import GEAR_RATIO
from service.cli import COMMANDS, build_app
from service.pipeline.analysis import SensorSpec, analyse_trace, sensor_spec
from simulator.encoder import synthesize_trace
from tests.diagnostics.signals import FS, closed_form_angle


def _steady_trace(tmp_path: Path, shaft_hz: float, duration_s: float = 4.0) -> Path:
    t = np.arange(0.0, duration_s + 1e-9, 1e-4)
    volts = synthesize_trace(t, closed_form_angle(t, shaft_hz, []), "driven-encoder", sample_rate_hz=FS)
    path = tmp_path / "steady.npy"
    np.save(path, volts)
    return path


class TestCrankRatio:
    @pytest.mark.parametrize("crank_ratio", [47.0 / 22.0, 22.0 / 47.0])
    def test_crank_speed_is_shaft_speed_times_the_sensors_ratio(self, tmp_path: Path, crank_ratio: float) -> None:
        """A step-down or a step-up gearbox: the ratio is used as given, never turned round."""
        shaft_hz = 12.0
        spec = SensorSpec(preset="driven-encoder", pulses_per_rev=60, threshold_v=None, hysteresis_v=None,
                          crank_ratio=crank_ratio, driven_ratio=1.0 / crank_ratio)
        result = analyse_trace(_steady_trace(tmp_path, shaft_hz), spec=spec, baseline=None, sample_rate_hz=FS)
        assert_allclose(result.extraction["shaft_hz"], shaft_hz, rtol=1e-4)
        assert_allclose(result.extraction["crank_hz"], shaft_hz * crank_ratio, rtol=1e-4)
        assert result.verdict == "no-baseline" and result.format == "npy"

    def test_sensor_spec_of_an_asset_is_np_over_ng(self) -> None:
        class Sensor:
            preset, pulses_per_rev, threshold_v, hysteresis_v, crank_ratio = "driven-encoder", 60, 3.5, None, 47 / 22

        class Asset:
            pinion_teeth, gear_teeth = 22, 47

        spec = sensor_spec(Sensor(), Asset())
        assert spec.driven_ratio == GEAR_RATIO == 22 / 47
        config = spec.config()
        assert (config.pulses_per_rev, config.threshold_v, config.crank_ratio) == (60, 3.5, 47 / 22)


class TestCommandRegistry:
    @pytest.mark.parametrize("command", sorted(COMMANDS))
    def test_each_loader_registers_its_command(self, command: str) -> None:
        app = build_app(command)
        assert command in app.commands

    def test_full_app_has_every_command(self) -> None:
        app = build_app()
        assert isinstance(app, click.Group)
        assert set(app.commands) == set(COMMANDS)


def test_baseline_from_recordings_keeps_each_recordings_cycle_reference(tmp_path: Path) -> None:
    """Recordings uploaded with a cylinder-1 TDC instant give a baseline holding the TDC-referenced
    0.5x phasor, read with each one's reference; every baseline holds the one referenced to 1.5x.

    Truth: tones of known phase at 0.5x and 1.5x (cosine phase at t = 0, a cylinder-1 TDC), so the
    referenced phasor is 100 exp(0.3i) °/s whatever other instant of TDC (every 2/f s) is given.
    """
    import cmath

    from diagnostics.cylinders import order_referenced
    from service.pipeline.analysis import TraceFile
    from service.pipeline.commissioning import commission_from_recordings
    from tests.diagnostics.signals import component_trace

    crank_hz = 25.0
    spec = SensorSpec.of_preset("driven-encoder")
    traces: list[TraceFile] = []
    for k, tdc in enumerate((2.0, 3.2, 4.4)):  # cylinder-1 TDCs: multiples of 2 / f = 0.08 s
        trace, _ = component_trace("driven-encoder", crank_hz, (("0.5x", 100.0, 0.3), ("1.5x", 20.0, -1.0)),
                                   duration_s=6.0, noise_v=0.02, seed=k)
        path = tmp_path / f"r{k}.npy"
        np.save(path, trace.voltage)
        traces.append(TraceFile(path=str(path), recording_id=k, sample_rate_hz=FS, cycle_reference_s=tdc))
    data = commission_from_recordings(traces, spec=spec, asset="a", sensor="driven-encoder", progress=lambda f: None)
    (point,) = data["grid"]
    bands = point["bands"]
    z = complex(bands["0.5x_cycle_re"]["mean"], bands["0.5x_cycle_im"]["mean"])
    assert abs(z - 100.0 * cmath.exp(0.3j)) < 1.5
    w = complex(bands["0.5x_1.5x_re"]["mean"], bands["0.5x_1.5x_im"]["mean"])
    assert abs(w - order_referenced(100.0 * cmath.exp(0.3j), 20.0 * cmath.exp(-1.0j))) < 1.5

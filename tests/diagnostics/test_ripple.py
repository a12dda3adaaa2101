"""Tests of diagnostics.ripple on synthetic IAS of known content.

Signals are built in the crank-angle domain (tests/diagnostics/_signals.py):
a smooth multi-tone IAS, optionally with short high-frequency bursts placed
on its true extrema (roots of the closed-form derivative), a steady tone and
white noise. Truths: the closed-form ripple RMS of the bursts; exact
invariances (scaling, offset, speed at a fixed number of samples per
revolution); separation of healthy from "cracked" across speeds, amplitudes
and noise seeds.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from diagnostics.errors import FeatureError
from diagnostics.ripple import ripple_index, ripple_measures
from tests.diagnostics import _signals as S

PER_REV = 200  # samples per crank revolution where the rate follows the speed
REVS = 120  # record length, crank revolutions
BURST = 0.04 * S.SMOOTH_RMS  # burst amplitude, °/s


def _at(crank_hz: float, revs: float = REVS, **kw: Any) -> tuple[np.ndarray, float]:
    fs = PER_REV * crank_hz
    return S.ias(crank_hz, fs, revs / crank_hz, **kw), fs


def _expected_index(burst: float, half_rev: float, per_rev: float = PER_REV,
                    window_rev: float = 0.05) -> float:
    """Closed form for isolated bursts inside non-overlapping windows.

    A burst a·cos²(πv/2b)·sin(2π·order·v) carries energy a²/2 · ∫cos⁴ = a²/2 · 0.75 b
    (revolutions); the window holds 2h+1 samples, h = round(window_rev·per_rev).
    With nothing away from the extrema: index = sqrt(energy·per_rev/(2h+1)) / rms.
    """
    h = round(window_rev * per_rev)
    return float(np.sqrt(burst**2 / 2 * 0.75 * half_rev * per_rev / (2 * h + 1)) / S.SMOOTH_RMS)


class TestClosedForm:
    def test_waveform_extrema_are_isolated(self) -> None:
        # precondition of the closed form: windows and bursts never overlap
        e = S.extrema(REVS)
        assert np.diff(e).min() > 2 * (0.05 + 0.04)

    def test_burst_ripple_matches_closed_form(self) -> None:
        x, fs = _at(25.0, revs=400, burst_deg_s=BURST)
        m = ripple_measures(x, fs, 25.0, max_hz=80 * 25.0)
        expected = _expected_index(BURST, 0.04)
        assert_allclose(m.near_index, expected, rtol=0.02)
        assert_allclose(m.fluctuation_rms_deg_s, S.SMOOTH_RMS, rtol=0.01)
        assert m.away_power < 1e-3 * m.peak_power
        # the burst train is deterministic: little of it reads as broadband floor
        assert m.floor_power < 0.03 * m.peak_power
        assert_allclose(m.index, expected, rtol=0.03)

    def test_coarser_analysis_grid_keeps_the_closed_form(self) -> None:
        # 800 samples per revolution and a residual band to 60 orders: the windows are
        # evaluated on a 4x coarser grid
        f, fs = 25.0, 800 * 25.0
        x = S.ias(f, fs, 300 / f, burst_deg_s=BURST)
        m = ripple_measures(x, fs, f, max_hz=60 * f)
        assert m.analysis_rate_hz < 0.3 * fs
        expected = _expected_index(BURST, 0.04, per_rev=m.analysis_rate_hz / f)
        assert_allclose(m.near_index, expected, rtol=0.02)
        assert_allclose(m.index, expected, rtol=0.03)

    def test_one_sample_per_pulse_is_interpolated(self) -> None:
        # an IAS at the pulse rate of the driven encoder (60 holes at 22/47 f: about
        # 28 samples per crank revolution) against the same waveform finely sampled;
        # slow bursts (carrier 9 orders, ±0.4 rev) stay inside the 5.3-13 order band
        f = 20.0
        kw: dict[str, Any] = {"burst_deg_s": BURST, "burst_half_rev": 0.4, "burst_order": 9.0}
        fine_fs, coarse_fs = 200 * f, 60 * f * S.GEAR
        fine = ripple_measures(S.ias(f, fine_fs, 15.0, **kw), fine_fs, f,
                               max_hz=13 * f)
        coarse = ripple_measures(S.ias(f, coarse_fs, 15.0, **kw), coarse_fs, f,
                                 max_hz=13 * f)
        assert coarse.analysis_rate_hz > 5 * coarse_fs
        assert coarse.extrema_count == fine.extrema_count
        assert_allclose(coarse.near_index, fine.near_index, rtol=0.002)
        # the floor estimate sees other bins at the other rate
        assert_allclose(coarse.index, fine.index, rtol=0.01)
        assert fine.index > 0.02

    def test_short_record_floor_bias(self) -> None:
        # over 120 revolutions the burst train's lines are not resolved and part of
        # it is taken for floor; the index reads low by a few per cent, not more
        x, fs = _at(25.0, burst_deg_s=BURST)
        m = ripple_measures(x, fs, 25.0, max_hz=80 * 25.0)
        assert 0.9 < m.index / _expected_index(BURST, 0.04) < 1.0

    def test_windows_sit_on_every_true_extremum(self) -> None:
        x, fs = _at(25.0)
        m = ripple_measures(x, fs, 25.0, edge_rev=8.0)
        e = S.extrema(REVS)
        inside = np.count_nonzero((e > 8.0) & (e < REVS - 8.0))
        assert abs(m.extrema_count - inside) <= 1
        assert_allclose(m.window_fraction, inside * 21 / ((REVS - 16) * PER_REV), rtol=0.02)

    def test_smooth_waveform_gives_zero(self) -> None:
        x, fs = _at(25.0)
        assert abs(ripple_index(x, fs, 25.0)) < 1e-5

    def test_steady_tone_counts_the_same_everywhere(self) -> None:
        # a steady high-order tone is deterministic fast content: it is not floor, and
        # its constant envelope gives the same power near and away from the extrema
        tone_amp = 2.0
        x, fs = _at(25.0, tone=(12.3, tone_amp))
        m = ripple_measures(x, fs, 25.0)
        assert_allclose([m.peak_power, m.away_power], tone_amp**2 / 2, rtol=0.01)
        assert m.floor_power < 0.01 * m.peak_power
        assert_allclose(m.index, tone_amp / np.sqrt(2) / S.SMOOTH_RMS, rtol=0.01)
        assert abs(m.excess_index) < 0.05 * m.index


class TestInvariance:
    @pytest.mark.parametrize("scale", [0.2, 3.0])
    def test_scaling_the_fluctuation_leaves_the_index(self, scale: float) -> None:
        x, fs = _at(30.0, burst_deg_s=BURST, noise_deg_s=0.3)
        ref = ripple_index(x, fs, 30.0)
        mean = x.mean()
        scaled = mean + scale * (x - mean)
        assert_allclose(ripple_index(scaled, fs, 30.0), ref, rtol=1e-9)
        assert_allclose(ripple_index(scaled + 1234.5, fs, 30.0), ref, rtol=1e-9)

    def test_same_angle_waveform_gives_same_index_at_any_speed(self) -> None:
        values = []
        for f in (20.0, 28.0, 40.0):
            x, fs = _at(f, burst_deg_s=BURST, noise_deg_s=0.3, seed=4)
            values.append(ripple_index(x, fs, f, max_hz=60 * f))
        assert_allclose(values, values[0], rtol=1e-6)

    def test_fixed_sample_rate_speeds_agree(self) -> None:
        # one acquisition rate for all speeds: samples per revolution differ
        # the only change is the window's length rounded to whole samples of the
        # analysis grid
        fs = 6000.0
        for f in (20.0, 30.0, 40.0):
            m = ripple_measures(S.ias(f, fs, 300 / f, burst_deg_s=BURST), fs, f,
                                max_hz=60 * f)
            expected = _expected_index(BURST, 0.04, per_rev=m.analysis_rate_hz / f)
            assert_allclose(m.near_index, expected, rtol=0.02)
            assert_allclose(m.index, expected, rtol=0.03)


class TestSeparation:
    def test_bursts_separate_from_healthy_over_speed_amplitude_and_noise(self) -> None:
        healthy, cracked = [], []
        for f in (20.0, 30.0, 40.0):
            for scale in (0.5, 1.0, 2.0):
                for seed in (1, 2):
                    kw: dict[str, Any] = {"scale": scale, "noise_deg_s": 0.5, "seed": seed}
                    fs = 5000.0
                    h = S.ias(f, fs, 6.0, **kw)
                    c = S.ias(f, fs, 6.0, burst_deg_s=BURST, **kw)
                    healthy.append(ripple_index(h, fs, f, max_hz=80 * f))
                    cracked.append(ripple_index(c, fs, f, max_hz=80 * f))
        assert max(np.abs(healthy)) < 0.005
        assert min(cracked) > 2.5 * max(healthy)
        # the cracked value does not drift with speed or amplitude
        assert_allclose(cracked, _expected_index(BURST, 0.04), rtol=0.12)

    def test_noise_stronger_than_the_ripple_cancels(self) -> None:
        # band noise power (≈3.6 (°/s)²) exceeds the ripple's (≈1.5): the excess still reads it
        fs, f = 6000.0, 30.0
        healthy, cracked = [], []
        for seed in range(6):
            h = ripple_measures(S.ias(f, fs, 4.0, noise_deg_s=2.0, seed=seed), fs, f)
            c = ripple_measures(S.ias(f, fs, 4.0, noise_deg_s=2.0, seed=seed,
                                      burst_deg_s=BURST), fs, f)
            assert h.away_power > 2.0 * c.peak_power - 2.0 * c.away_power
            assert abs(h.peak_power - h.away_power) < 0.15 * h.away_power
            healthy.append(h.index)
            cracked.append(c.index)
        assert_allclose(cracked, _expected_index(BURST, 0.04), rtol=0.15)
        # the noise floor of the index falls only as (record length)^(-1/4): at this
        # signal-to-noise ratio and 4 s the separation is about a factor of two
        assert max(np.abs(healthy)) < 0.6 * min(cracked)


class TestErrors:
    def test_nan(self) -> None:
        x, fs = _at(25.0)
        x[100] = np.nan
        with pytest.raises(FeatureError, match="NaN"):
            ripple_index(x, fs, 25.0)

    def test_not_1d(self) -> None:
        with pytest.raises(FeatureError, match="1-D"):
            ripple_index(np.ones((10, 10)), 1000.0, 20.0)

    @pytest.mark.parametrize(("fs", "f"), [(0.0, 20.0), (1000.0, -1.0), (float("nan"), 20.0)])
    def test_bad_rates(self, fs: float, f: float) -> None:
        with pytest.raises(FeatureError, match="positive finite"):
            ripple_index(np.ones(1000), fs, f)

    def test_too_short(self) -> None:
        x, fs = _at(25.0)
        with pytest.raises(FeatureError, match="too short"):
            ripple_index(x[: 20 * PER_REV], fs, 25.0)

    def test_no_residual_band(self) -> None:
        x, fs = _at(25.0)
        with pytest.raises(FeatureError, match="no residual band"):
            ripple_index(x, fs, 25.0, max_hz=5.5 * 25.0)

    def test_sample_rate_too_low_for_the_band(self) -> None:
        with pytest.raises(FeatureError, match="no residual band"):
            ripple_index(np.ones(4000), 200.0, 20.0)

    def test_constant_speed(self) -> None:
        with pytest.raises(FeatureError, match="no fluctuation"):
            ripple_index(np.full(40_000, 3000.0), 5000.0, 25.0)

    def test_edge_shorter_than_taper(self) -> None:
        x, fs = _at(25.0)
        with pytest.raises(FeatureError, match="edge_rev"):
            ripple_measures(x, fs, 25.0, taper_rev=4.0, edge_rev=2.0)


class TestProperties:
    @settings(max_examples=25, deadline=None)
    @given(scale=st.floats(0.01, 100.0), offset=st.floats(-5000.0, 5000.0))
    def test_scale_and_offset(self, scale: float, offset: float) -> None:
        x, fs = _CRACKED
        ref = ripple_index(x, fs, 30.0)
        assert_allclose(ripple_index(offset + scale * (x - x.mean()), fs, 30.0), ref,
                        rtol=1e-7)


_CRACKED = _at(30.0, burst_deg_s=BURST, noise_deg_s=0.3)

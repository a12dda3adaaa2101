"""Commissioning a baseline from a machine's own healthy records.

Truth from outside the code under test:

- the encoder's hole errors and its eccentricity are drawn here, and the traces are
  synthesised from the closed-form shaft angle by the simulator's encoder model
  (``tests/diagnostics/signals.py``), with engine orders whose amplitudes are known;
- band widths against the ISO 16269-6:2014 Annex F factor (n = 4, p = 0.99, γ = 0.90:
  6.3722) applied to a hand-computed mean and standard deviation;
- the re-based crack signatures against their formula evaluated by hand.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from diagnostics import Features, sensor_config
from diagnostics.baseline import Baseline, baseline_from_features
from diagnostics.commission import (
    CommissioningRecord,
    commission_baseline,
    commissioned_severity,
    locked_engine_order,
)
from diagnostics.errors import BaselineError, InsufficientDataError
from diagnostics.extract import extract
from diagnostics.rules import diagnose, rule_preset
from diagnostics.severity import SeverityModel
from diagnostics.tolerance import ToleranceSpec

from .signals import component_trace

N = 60
SENSOR = sensor_config("driven-encoder")
_rng = np.random.default_rng(20261224)
#: 0.15 deg RMS random hole error plus a 0.25 deg once-per-revolution eccentricity term.
ECCENTRICITY_RAD = np.deg2rad(0.25)
ECCENTRICITY_PHASE = 0.7
HOLE_ERRORS = (_rng.normal(0.0, np.deg2rad(0.15), N)
               + ECCENTRICITY_RAD * np.sin(2 * np.pi * np.arange(N) / N + ECCENTRICITY_PHASE))
SPEEDS_HZ = (20.0, 28.0, 36.0)
#: Engine orders of the healthy machine, deg/s (each record varies them by ±3 %).
ENGINE = (("0.5x", 60.0, 0.3), ("1x", 30.0, 1.0), ("1.5x", 20.0, 0.2))


def _record(speed_hz: float, rng: np.random.Generator, extra: tuple[tuple[str, float, float], ...] = ()):
    tones = [(lab, a * (1.0 + 0.03 * rng.normal()), p) for lab, a, p in ENGINE] + list(extra)
    trace, truth = component_trace("driven-encoder", speed_hz + rng.uniform(-0.3, 0.3), tones, duration_s=10.0,
                                   geometric_error_rad=HOLE_ERRORS, noise_v=0.02, seed=int(rng.integers(2**31)),
                                   start_angle_rad=float(rng.uniform(0.0, 2 * np.pi)))
    return trace, truth


@pytest.fixture(scope="module")
def commissioned() -> Baseline:
    rng = np.random.default_rng(4)
    records = [CommissioningRecord(_record(s, rng)[0], label=f"{s:g} Hz #{i}")
               for s in SPEEDS_HZ for i in range(3)]
    return commission_baseline(records, SENSOR, asset="machine-7")


def _true_spacing() -> np.ndarray:
    return 2 * np.pi / N + np.roll(HOLE_ERRORS, -1) - HOLE_ERRORS


class TestSelfCalibration:
    def test_recovers_the_drawn_hole_errors_and_eccentricity(self, commissioned: Baseline) -> None:
        cal = commissioned.encoder_calibration
        assert cal is not None and cal.pulses_per_rev == N
        got = np.asarray(cal.spacing_rad)
        true = _true_spacing()
        # hole 0 of the calibration is wherever the first record started: align by the best shift
        shift = min(range(N), key=lambda s: float(np.sum((got - np.roll(true, -s)) ** 2)))
        err = got - np.roll(true, -shift)
        spread = float(np.std(true - 2 * np.pi / N))
        assert float(np.max(np.abs(err))) < 0.02 * spread + 2e-5  # rad; the spacing errors are ~4e-3
        # the eccentricity's once-per-revolution term in particular
        harmonic = abs(np.fft.rfft(got - 2 * np.pi / N)[1]) / abs(np.fft.rfft(true - 2 * np.pi / N)[1])
        assert harmonic == pytest.approx(1.0, abs=0.02)

    def test_later_records_keep_their_true_orders(self, commissioned: Baseline) -> None:
        rng = np.random.default_rng(99)
        # a later record with a driven-shaft line of its own (as a crack would add)
        trace, truth = _record(24.0, rng, extra=(("3fd", 2.0, 0.4),))
        raw = extract(trace, SENSOR).components
        fixed = extract(trace, SENSOR, calibration=commissioned.encoder_calibration).components
        assert raw["1fd"] > 1.0  # the eccentricity, uncalibrated, reads as several deg/s of 1fd
        for label in ("0.5x", "1x", "1.5x"):
            assert fixed[label] == pytest.approx(truth[label], rel=0.01)
        assert fixed["3fd"] == pytest.approx(2.0, rel=0.1)
        assert fixed["1fd"] < 0.2

    def test_coverage_and_note_are_stated(self, commissioned: Baseline) -> None:
        tol = commissioned.metadata["tolerance"]
        assert (tol["coverage"], tol["confidence"]) == (0.99, 0.95)
        assert [s["records"] for s in tol["speeds"]] == [3, 3, 3]
        assert [round(s["crank_hz"]) for s in tol["speeds"]] == [20, 28, 36]
        com = commissioned.metadata["commissioning"]
        assert com["records"] == 9 and com["self_calibrated"]
        assert com["self_calibration"].startswith("self-calibrated from 9 records")

    def test_round_trips_with_its_calibration(self, commissioned: Baseline) -> None:
        back = Baseline.from_json(commissioned.to_json())
        assert back.encoder_calibration == commissioned.encoder_calibration
        assert back.metadata == commissioned.metadata

    def test_new_healthy_records_are_normal(self, commissioned: Baseline) -> None:
        from diagnostics.features import features_from_extraction

        rng = np.random.default_rng(31)
        for speed in (20.0, 24.0, 36.0):
            trace, _ = _record(speed, rng)
            ex = extract(trace, SENSOR, calibration=commissioned.encoder_calibration)
            verdict = diagnose(features_from_extraction(ex), commissioned, rules=rule_preset("sideband")).verdict
            assert verdict == "normal", (speed, verdict)


def test_a_crankshaft_pickup_is_not_self_calibrated() -> None:
    # every integer engine order is a harmonic of the flywheel: 1x is the first locked one
    assert locked_engine_order(sensor_config("flywheel-pickup"), 300.0) == 1.0
    # on the driven shaft 0.5x sits at 47/44 = 1.068 orders: locked only in a record of < 15 revolutions
    assert locked_engine_order(SENSOR, 10.0) == 0.5
    assert locked_engine_order(SENSOR, 200.0) is None


def test_short_records_are_not_self_calibrated() -> None:
    from diagnostics.commission import self_calibrate
    from diagnostics.pulses import detect_pulses

    rng = np.random.default_rng(3)
    trains = []
    for _ in range(3):  # 1.4 s at 20 Hz: 13 revolutions, 0.068 x 13 < 1 beat cycle of 0.5x
        trace, _ = component_trace("driven-encoder", 20.0, ENGINE, duration_s=1.4, geometric_error_rad=HOLE_ERRORS,
                                   noise_v=0.02, seed=int(rng.integers(1000)))
        trains.append(detect_pulses(trace, SENSOR))
    cal, note = self_calibrate(trains, SENSOR)
    assert cal is None
    assert note.startswith("not self-calibrated: engine order 0.5x lies on a harmonic")


def test_malformed_signature_tables_are_dropped(commissioned: Baseline) -> None:
    model = SeverityModel(metadata={"crack_signatures": {"5fd": [{"crank_hz": "x"}, {"crank_hz": 28.0}],
                                                         "sideband_index": "not a list"}})
    rebased = commissioned_severity(model, commissioned).metadata["crack_signatures"]
    assert rebased == {"5fd": [], "sideband_index": []}


def _feats(crank_hz: float, half: float, ripple: float = 0.1) -> Features:
    return Features(crank_hz=crank_hz, components={"0.5x": half, "5fd": 0.2 * half}, ripple_index=ripple,
                    duration_s=10.0)


class TestToleranceBands:
    VALUES = (10.0, 11.0, 12.0, 13.5)

    def test_band_is_mean_plus_minus_k_s(self) -> None:
        feats = [_feats(20.0 + 0.05 * i, v) for i, v in enumerate(self.VALUES)]
        bl = baseline_from_features(feats, asset="m", sensor="driven-encoder",
                                    tolerance=ToleranceSpec(coverage=0.99, confidence=0.90))
        band = bl.grid[0].bands["0.5x"]
        v = np.array(self.VALUES)
        mean, s = v.mean(), v.std(ddof=1)
        iso = 6.3722  # ISO 16269-6:2014 Table F.3, n = 4, p = 0.99, γ = 0.90
        assert band.mean == pytest.approx(mean, rel=1e-12)
        assert band.max - mean == pytest.approx(iso * s, rel=2e-5)
        assert mean - band.min == pytest.approx(iso * s, rel=2e-5)
        assert band.count == 4
        assert bl.metadata["tolerance"]["speeds"][0]["k_factor"] == pytest.approx(iso, abs=1e-4)

    def test_plain_bands_unchanged_without_a_tolerance(self) -> None:
        feats = [_feats(20.0, v) for v in self.VALUES]
        band = baseline_from_features(feats, asset="m", sensor="s").grid[0].bands["0.5x"]
        assert (band.min, band.max) == (10.0, 13.5)

    def test_speed_fit_for_six_or_more(self) -> None:
        # 0.5x = 2 + 0.5 f exactly plus small known residuals: the fit removes the slope
        speeds = np.array([19.5, 19.7, 19.9, 20.1, 20.3, 20.5])
        resid = np.array([0.01, -0.02, 0.015, -0.01, 0.0, 0.005])
        feats = [_feats(float(f), float(2 + 0.5 * f + r)) for f, r in zip(speeds, resid, strict=True)]
        bl = baseline_from_features(feats, asset="m", sensor="s", grid_hz=[20.0], tolerance=ToleranceSpec())
        band = bl.grid[0].bands["0.5x"]
        assert band.mean == pytest.approx(12.0, abs=0.01)
        assert band.width < 0.5  # plain statistics would span the 0.5 deg/s of the trend
        assert bl.metadata["tolerance"]["speeds"][0]["speed_fit"] is True

    def test_sparse_speed_refused_with_its_count(self) -> None:
        feats = [_feats(20.0, v) for v in self.VALUES] + [_feats(30.0, 5.0), _feats(30.1, 5.5)]
        with pytest.raises(InsufficientDataError, match=r"30 Hz: 2"):
            baseline_from_features(feats, asset="m", sensor="s", grid_hz=[20.0, 30.0], tolerance=ToleranceSpec(),
                                   refuse_sparse=True)
        bl = baseline_from_features(feats, asset="m", sensor="s", tolerance=ToleranceSpec())
        assert bl.grid_hz == (20.0,)
        assert bl.metadata["tolerance"]["skipped"] == [{"crank_hz": pytest.approx(30.05), "records": 2}]

    def test_one_record_per_speed_cannot_make_a_tolerance_band(self) -> None:
        with pytest.raises(BaselineError, match="at least 2"):
            baseline_from_features([_feats(20.0, 1.0)], asset="m", sensor="s", min_count=1,
                                   tolerance=ToleranceSpec())

    def test_false_alarm_rate_of_new_healthy_values(self) -> None:
        # 4 records per speed at 3 speeds, then 2000 new healthy draws judged against the bands
        rng = np.random.default_rng(5)
        truth = {20.0: (50.0, 3.0), 30.0: (40.0, 2.0), 40.0: (30.0, 2.5)}
        outside = total = 0
        for trial in range(40):
            feats = [_feats(f + rng.uniform(-0.2, 0.2), float(rng.normal(m, s)))
                     for f, (m, s) in truth.items() for _ in range(4)]
            bl = baseline_from_features(feats, asset="m", sensor="s", tolerance=ToleranceSpec())
            for f, (m, s) in truth.items():
                band = bl.require_bands_at(bl.grid_hz[list(truth).index(f)])["0.5x"]
                new = rng.normal(m, s, 50)
                outside += int(np.sum((new < band.min) | (new > band.max)))
                total += new.size
            assert trial >= 0
        assert outside / total < 0.01


class TestPooledSpread:
    """Four records at each of five speeds: one relative spread per feature from all twenty (ν = 15).

    Truth computed here by hand: log values, each speed's mean, the pooled residual variance, and the
    factor at (n = 4, ν = 15), itself checked against a Monte Carlo and its limits in test_tolerance.
    """

    SPEEDS = (22.0, 26.0, 30.0, 34.0, 38.0)

    def _records(self, seed: int = 11) -> tuple[list[Features], dict[float, np.ndarray]]:
        rng = np.random.default_rng(seed)
        feats, logs = [], {}
        for f in self.SPEEDS:
            level = 120.0 * (22.0 / f) ** 1.5  # a level that changes with speed, a spread that does not
            v = level * np.exp(rng.normal(0.0, 0.03, 4))
            logs[f] = np.log(v)
            w = [complex(0.6, 0.8) * level * (1.0 + 0.05 * complex(rng.normal(), rng.normal())) for _ in range(4)]
            feats += [Features(crank_hz=f + rng.uniform(-0.3, 0.3), components={"0.5x": float(x), "5fd": 1.0},
                               ripple_index=0.1, duration_s=10.0,
                               indices={"0.5x_1.5x_re": z.real, "0.5x_1.5x_im": z.imag})
                      for x, z in zip(v, w, strict=True)]
        return feats, logs

    def test_log_bands_from_the_pooled_spread(self) -> None:
        from diagnostics.tolerance import tolerance_factor

        feats, logs = self._records()
        bl = baseline_from_features(feats, asset="m", sensor="s", grid_hz=self.SPEEDS, tolerance=ToleranceSpec())
        s = math.sqrt(sum(float(np.sum((y - y.mean()) ** 2)) for y in logs.values()) / 15.0)
        k = tolerance_factor(4, dof=15)
        assert k == pytest.approx(4.132, abs=1e-3)
        for g, point in zip(self.SPEEDS, bl.grid, strict=True):
            band, y = point.bands["0.5x"], logs[g]
            assert band.mean == pytest.approx(math.exp(y.mean()), rel=1e-12)
            assert band.max == pytest.approx(max(math.exp(y.mean() + k * s), math.exp(y.max())), rel=1e-12)
            assert band.min == pytest.approx(min(math.exp(y.mean() - k * s), math.exp(y.min())), rel=1e-12)
        tol = bl.metadata["tolerance"]
        assert tol["pooled"]["dof"] == 15 and "0.5x" in tol["pooled"]["features"]
        assert [sp["k_factor"] for sp in tol["speeds"]] == pytest.approx([k] * 5, rel=1e-9)
        # each speed alone: k(4, 3) = 8.22 on its own spread, about twice as wide
        alone = baseline_from_features(feats, asset="m", sensor="s", grid_hz=self.SPEEDS, tolerance=ToleranceSpec(),
                                       pool_speeds=False)
        assert alone.metadata["tolerance"]["pooled"] is None
        assert alone.metadata["tolerance"]["speeds"][0]["k_factor"] == pytest.approx(8.2207, abs=1e-4)

    def test_a_day_at_the_noise_floor_neither_widens_the_bands_nor_unpools_the_feature(self) -> None:
        """The sideband index has the noise subtracted (``sqrt(max(excess, 0))``): on a day its sidebands
        sit at the noise it reads 0, or a tenth of its level. Such a record enters the pooled log spread at
        half its speed's median, so the upper edges move little, and it stays in its band.

        Truth by hand: the log-domain pooled edges of the same records with that one value floored, against
        the clean set's and the unfloored log's (a tenth would have tripled the edges' distance from the
        centre). The index's day-to-day spread of a machine is about 0.3 in log (docs/crack.md)."""
        from diagnostics.baseline import LOG_FLOOR_FRACTION
        from diagnostics.tolerance import tolerance_factor

        rng = np.random.default_rng(5)
        logs = {f: math.log(0.04) + rng.normal(0.0, 0.3, 4) for f in self.SPEEDS}

        def records(first_value: float | None) -> list[Features]:
            out = []
            for f in self.SPEEDS:
                for j, y in enumerate(logs[f]):
                    v = first_value if (f == self.SPEEDS[0] and j == 0 and first_value is not None) else math.exp(y)
                    out.append(Features(crank_hz=f, components={"0.5x": 100.0, "5fd": 1.0}, ripple_index=0.1,
                                        duration_s=10.0, indices={"sideband_index": float(v)}))
            return out

        def bands(first_value: float | None) -> Baseline:
            return baseline_from_features(records(first_value), asset="m", sensor="s", grid_hz=self.SPEEDS,
                                          tolerance=ToleranceSpec())

        k = tolerance_factor(4, dof=15)
        clean = bands(None)
        level = math.exp(logs[self.SPEEDS[0]][0])
        for low in (0.0, 0.1 * level):
            bl = bands(low)
            assert "sideband_index" in bl.metadata["tolerance"]["pooled"]["features"]
            y = dict(logs)
            values = np.exp(logs[self.SPEEDS[0]])
            values[0] = low
            y[self.SPEEDS[0]] = np.log(np.maximum(values, LOG_FLOOR_FRACTION * np.median(values)))
            s = math.sqrt(sum(float(np.sum((v - v.mean()) ** 2)) for v in y.values()) / 15.0)
            for g, point, before in zip(self.SPEEDS, bl.grid, clean.grid, strict=True):
                band = point.bands["sideband_index"]
                assert band.max == pytest.approx(max(math.exp(y[g].mean() + k * s), math.exp(y[g].max())), rel=1e-12)
                if g != self.SPEEDS[0]:
                    assert band.max < 1.35 * before.bands["sideband_index"].max
            assert bl.grid[0].bands["sideband_index"].min <= low
            if low > 0.0:
                y[self.SPEEDS[0]] = np.log(values)
                raw = math.sqrt(sum(float(np.sum((v - v.mean()) ** 2)) for v in y.values()) / 15.0)
                assert raw > 1.6 * s

    def test_phasor_parts_pooled_relative_to_the_phasor(self) -> None:
        from diagnostics.tolerance import tolerance_factor

        feats, _ = self._records()
        bl = baseline_from_features(feats, asset="m", sensor="s", grid_hz=self.SPEEDS, tolerance=ToleranceSpec())
        rel, centres = [], []
        for g in self.SPEEDS:
            z = np.array([complex(f.value("0.5x_1.5x_re"), f.value("0.5x_1.5x_im")) for f in feats
                          if abs(f.crank_hz - g) < 1.0])
            c = z.mean()
            centres.append(c)
            rel.append((z.real - c.real) / abs(c))
        s = math.sqrt(sum(float(np.sum(r * r)) for r in rel) / 15.0)
        k = tolerance_factor(4, dof=15)
        for point, c in zip(bl.grid, centres, strict=True):
            band = point.bands["0.5x_1.5x_re"]
            assert band.mean == pytest.approx(c.real, rel=1e-12)
            assert band.std == pytest.approx(s * abs(c), rel=1e-12)
            assert band.max >= c.real + k * s * abs(c) - 1e-9
        assert "0.5x_1.5x_re" in bl.metadata["tolerance"]["pooled"]["features"]

    def test_covered_range_is_the_grid_plus_the_tolerance(self) -> None:
        feats, _ = self._records()
        bl = baseline_from_features(feats, asset="m", sensor="s", grid_hz=self.SPEEDS, tolerance_hz=1.0,
                                    tolerance=ToleranceSpec())
        assert bl.metadata["tolerance"]["covered_hz"] == [21.0, 39.0]
        assert bl.speed_range_hz == (21.0, 39.0)
        # within the tolerance of the outermost speed the end's bands, held flat; beyond it none
        assert bl.bands_at(38.95) == bl.grid[-1].bands and bl.bands_at(21.05) == bl.grid[0].bands
        assert bl.bands_at(39.05) is None and bl.bands_at(20.9) is None
        d = diagnose(feats[-1].__class__(crank_hz=38.9, components=feats[-1].components, ripple_index=0.1,
                                         duration_s=10.0, indices=feats[-1].indices), bl,
                     rules=rule_preset("paper"))
        assert d.verdict == "normal", d.reason
        back = Baseline.from_json(bl.to_json())
        assert back.speed_range_hz == (21.0, 39.0)

class TestCancellationResidualSpread:
    """1x, the cylinders' cancellation residual, moves with the day's imbalance by the gas-torque response
    that 0.5x carries: its spread is pooled relative to 0.5x's level at each speed, not to its own level.

    Truth from a generator written here: at five speeds 1x is normal with a standard deviation of 2 % of
    that speed's 0.5x level and a mean 6 to 25 of those deviations (its spread relative to its own level
    then varies fourfold over the speeds, as the cancellation residual's does); the band against a formula
    computed by hand, its coverage against the normal law's closed form, the factor against
    :func:`~diagnostics.tolerance.tolerance_factor` (itself against published tables in test_tolerance).
    """

    SPEEDS = (22.0, 26.0, 30.0, 34.0, 38.0)
    SPREAD = 0.02  # 1x's standard deviation, as a fraction of 0.5x's level
    MEAN_IN_SPREADS = (6.0, 20.0, 10.0, 25.0, 8.0)

    def _truth(self) -> list[tuple[float, float, float]]:
        """(speed Hz, 0.5x level deg/s, 1x standard deviation deg/s) per speed; 1x's mean is below."""
        out = []
        for f in self.SPEEDS:
            level = 120.0 * (22.0 / f) ** 1.5
            out.append((f, level, self.SPREAD * level))
        return out

    def _records(self, rng: np.random.Generator) -> list[Features]:
        feats = []
        for (f, level, sd), m in zip(self._truth(), self.MEAN_IN_SPREADS, strict=True):
            for _ in range(4):
                x = float(rng.normal(m * sd, sd))
                # the same values under a name without that pooling ("3x"): pooled in the log domain
                feats.append(Features(crank_hz=f, components={"0.5x": level * (1.0 + 0.03 * float(rng.normal())),
                                                              "1x": x, "3x": x, "5fd": 1.0},
                                      ripple_index=0.1, duration_s=10.0))
        return feats

    def test_band_is_centre_plus_minus_k_s_level(self) -> None:
        from diagnostics.tolerance import tolerance_factor

        feats = self._records(np.random.default_rng(8))
        bl = baseline_from_features(feats, asset="m", sensor="s", grid_hz=self.SPEEDS, tolerance=ToleranceSpec())
        by_speed = {g: [f for f in feats if f.crank_hz == g] for g in self.SPEEDS}
        levels = {g: float(np.mean([f.value("0.5x") for f in fs])) for g, fs in by_speed.items()}
        x = {g: np.array([f.value("1x") for f in fs]) for g, fs in by_speed.items()}
        s = math.sqrt(sum(float(np.sum(((v - v.mean()) / levels[g]) ** 2)) for g, v in x.items()) / 15.0)
        k = tolerance_factor(4, coverage=0.9999, dof=15)
        assert k > tolerance_factor(4, dof=15) * 1.3  # at a hundredth of the exceedance of p = 0.99
        for point in bl.grid:
            g = point.crank_hz
            band = point.bands["1x"]
            assert band.mean == pytest.approx(x[g].mean(), rel=1e-12)
            assert band.std == pytest.approx(s * levels[g], rel=1e-12)
            assert band.max == pytest.approx(max(x[g].mean() + k * s * levels[g], x[g].max()), rel=1e-12)
        pooled = bl.metadata["tolerance"]["pooled"]
        assert pooled["relative_to"] == {"1x": "0.5x"}
        # the k stated per speed is the baseline's own coverage's; 1x's is stated by its coverage
        assert [sp["k_factor"] for sp in bl.metadata["tolerance"]["speeds"]] == pytest.approx(
            [tolerance_factor(4, dof=15)] * 5, rel=1e-9)
        assert pooled["coverage"] == {"1x": pytest.approx(0.9999, abs=1e-12)}

    def test_covers_its_stated_proportion_at_every_speed(self) -> None:
        """Over 300 commissionings, the share whose 1x band covers p = 0.9999 of the healthy population at
        a speed is the stated confidence γ = 0.95 at every speed; pooled in the log domain (the same values
        under another name, covering 0.99) it falls far below γ where 1x is small against its spread."""
        from scipy.stats import norm

        rng = np.random.default_rng(9)
        truth = self._truth()
        trials = 300
        covered = np.zeros((2, len(truth)))
        for _ in range(trials):
            bl = baseline_from_features(self._records(rng), asset="m", sensor="s", grid_hz=self.SPEEDS,
                                        tolerance=ToleranceSpec())
            for i, ((_, _, sd), m, point) in enumerate(zip(truth, self.MEAN_IN_SPREADS, bl.grid, strict=True)):
                for row, (name, p) in enumerate((("1x", 0.9999), ("3x", 0.99))):
                    band = point.bands[name]
                    share = norm.cdf((band.max - m * sd) / sd) - norm.cdf((band.min - m * sd) / sd)
                    covered[row, i] += share >= p
        confidence = covered / trials
        # binomial standard deviation of a 0.95 share over 300 trials: 1.3 %
        assert np.all(confidence[0] >= 0.95 - 3 * 0.0126), confidence[0]
        assert confidence[1].min() < 0.8, confidence[1]


class TestCommissionedSeverity:
    def test_signatures_rebased_on_the_machine(self, commissioned: Baseline) -> None:
        ratios = [1.0, 0.5, 0.3]
        model = SeverityModel(metadata={"crack_signatures": {"5fd": [
            {"crank_hz": 28.0, "stiffness_ratios": ratios, "values": [0.1, 0.6, 2.1]},
            {"crank_hz": 80.0, "stiffness_ratios": ratios, "values": [0.1, 0.6, 2.1]}]}})
        rebased = commissioned_severity(model, commissioned)
        tables = rebased.metadata["crack_signatures"]["5fd"]
        assert [t["crank_hz"] for t in tables] == [28.0]  # 80 Hz is outside the baseline
        bands = commissioned.bands_at(28.0)
        assert bands is not None
        m = bands["5fd"].mean
        assert tables[0]["values"] == pytest.approx([m, math.hypot(m, 0.5), math.hypot(m, 2.0)])

    def test_the_crack_gate_reads_the_machine(self, commissioned: Baseline) -> None:
        from diagnostics.features import features_from_extraction

        trace, _ = _record(28.0, np.random.default_rng(8))
        ex = extract(trace, SENSOR, calibration=commissioned.encoder_calibration)
        feats = features_from_extraction(ex)
        bands = commissioned.bands_at(feats.crank_hz)
        assert bands is not None
        threshold = bands["sideband_index"].max + max(0.35 * bands["sideband_index"].width, 0.001)
        for rise, seen in ((10.0 * threshold, True), (0.0, False)):
            model = SeverityModel(metadata={"crack_signatures": {"sideband_index": [
                {"crank_hz": s, "stiffness_ratios": [1.0, 0.3], "values": [0.0, rise]} for s in commissioned.grid_hz]}})
            bl = Baseline(asset=commissioned.asset, sensor=commissioned.sensor, grid=commissioned.grid,
                          provenance=commissioned.provenance, severity=commissioned_severity(model, commissioned))
            d = diagnose(feats, bl, rules=rule_preset("sideband"))
            assert d.verdict == "normal"
            assert d.crack_assessable is seen, d.notes

"""The baseline fit check against closed-form order scalings of a two-cylinder engine.

Truth from outside the code under test: a four-stroke twin with a 180° crank written out
here as phasor sums. Cylinder 1 puts ``a_n exp(i phi_n)`` at crank order n; cylinder 2 fires
540° later, ``exp(-i n 3 pi)`` times its own torque, so the half orders add at 90°, 1x (and 3x)
cancel to the cylinders' imbalance and 2x adds. A misfire of fraction m scales one cylinder's
torque by ``1 - m``; a machine with s times the combustion scales both by s. The baseline's
bands are built here from healthy draws of that engine (a few per cent of combustion and of
imbalance), and the features from the phasors, the order-referenced 0.5x as
``|z_0.5| exp(i (3 arg z_0.5 - arg z_1.5))``.
"""

from __future__ import annotations

import cmath
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from diagnostics.baseline import Band, Baseline, GridPoint, Provenance
from diagnostics.features import Features
from diagnostics.fit_check import (
    COHERENCE_LIMIT,
    FULL_MISFIRE_DROP,
    RESIDUAL_EDGE,
    RESIDUAL_RISE,
    TURN_FRACTION,
    check_fit,
    ideal_order_turn_deg,
    misfire_fraction_of_drop,
    turn_threshold_deg,
)
from diagnostics.rules import RULE_PRESETS, RuleConfig, diagnose
from diagnostics.verdicts import FAULT_VERDICTS, VERDICTS

ORDERS = (0.5, 1.0, 1.5, 2.0, 2.5)
#: One cylinder's torque response per order at the sensor: amplitude (°/s) and phase (rad).
AMPLITUDE = {0.5: 57.0, 1.0: 20.0, 1.5: 8.0, 2.0: 1.0, 2.5: 5.0}
PHASE = {0.5: 0.4, 1.0: -1.1, 1.5: 2.0, 2.0: 0.3, 2.5: -2.5}
#: Crank angle of cylinder 2's firing after cylinder 1's, rad.
FIRING_2 = 3.0 * math.pi


def label(n: float) -> str:
    return f"{n:g}x"


def engine_phasors(*, combustion: float = 1.0, cyl1: float = 1.0, cyl2: float = 1.0) -> dict[float, complex]:
    """Each order's phasor of the twin: cylinder k's torque scaled by ``combustion * cylk``."""
    out = {}
    for n in ORDERS:
        z1 = AMPLITUDE[n] * cmath.exp(1j * PHASE[n])
        out[n] = combustion * (cyl1 * z1 + cyl2 * z1 * cmath.exp(-1j * n * FIRING_2))
    return out


def features_of(z: dict[float, complex], crank_hz: float = 30.0, *, sideband: float = 0.01) -> Features:
    w = abs(z[0.5]) * cmath.exp(1j * (3.0 * cmath.phase(z[0.5]) - cmath.phase(z[1.5])))
    comps = {label(n): abs(v) for n, v in z.items()}
    comps.update({"5fd": 1.0})
    return Features(crank_hz=crank_hz, components=comps, ripple_index=0.01,
                    indices={"sideband_index": sideband, "0.5x_1.5x_re": w.real, "0.5x_1.5x_im": w.imag})


def twin_draws(n: int, seed: int, combustion: float, imbalance: float) -> list[Features]:
    """Healthy records of the twin: combustion within ±``combustion``, the cylinders' imbalance
    (cylinder 1 minus 2) within ±``imbalance``, each drawn uniformly per record."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        c = float(rng.uniform(1.0 - combustion, 1.0 + combustion))
        e = float(rng.uniform(-imbalance, imbalance))
        out.append(features_of(engine_phasors(combustion=c, cyl1=1.0 + e / 2, cyl2=1.0 - e / 2)))
    return out


def healthy_draws(n: int = 20, seed: int = 3) -> list[Features]:
    """Healthy records of the reference twin: combustion within ±3 %, imbalance within ±4 %."""
    return twin_draws(n, seed, 0.03, 0.04)


def baseline_of(records: list[Features]) -> Baseline:
    names = sorted(records[0].values())
    bands = {k: Band.from_values([r.values()[k] for r in records]) for k in names}
    grid = (GridPoint(20.0, bands), GridPoint(40.0, bands))
    return Baseline(asset="twin#1", sensor="driven-encoder", grid=grid,
                    provenance=Provenance(source="simulation", seed=1, created_at="2026-12-24T00:00:00Z"))


@pytest.fixture(scope="module")
def baseline() -> Baseline:
    return baseline_of(healthy_draws())


class TestCommonFactor:
    """Every cylinder's torque scaled alike: a common factor, no witness, a mismatch."""

    @pytest.mark.parametrize(("s", "side"), [(0.42, "below"), (0.6, "below"), (1.5, "above"), (2.4, "above")])
    def test_every_engine_order_scaled_is_a_mismatch(self, baseline: Baseline, s: float, side: str) -> None:
        z = engine_phasors(combustion=s)
        bands = baseline.bands_at(30.0)
        assert bands is not None
        fit = check_fit(features_of(z), bands)
        # closed form: each half order is s times the healthy (imbalance-free) sum; the bands' means
        # are the draws' means, so the factor is s times the mean's own ratio to the healthy sum
        means = [bands[label(n)].mean / abs(engine_phasors()[n]) for n in (0.5, 1.5, 2.5)]
        assert_allclose(fit.factor, s / math.exp(np.mean(np.log(means))), rtol=1e-9)
        assert fit.checked and not fit.fits and fit.side == side
        # scaling does not turn 0.5x against 1.5x: w(s z) = s w(z), the turn is the unscaled record's
        unscaled = check_fit(features_of(engine_phasors()), bands)
        assert fit.turn_deg is not None and unscaled.turn_deg is not None
        assert_allclose(fit.turn_deg, unscaled.turn_deg, atol=1e-9)
        assert fit.residual_ratio is not None and fit.residual_ratio < RESIDUAL_RISE

    @pytest.mark.parametrize("rules", sorted(RULE_PRESETS))
    def test_mismatch_verdict_is_no_fault_and_says_why(self, baseline: Baseline, rules: str) -> None:
        d = diagnose(features_of(engine_phasors(combustion=0.5)), baseline, rules=RULE_PRESETS[rules])
        assert d.verdict == "baseline-mismatch" and d.verdict in VERDICTS and d.verdict not in FAULT_VERDICTS
        assert d.cylinder is None and d.fit is not None and not d.fit.fits
        assert {f.rule for f in d.findings} == {"fit"}
        assert [f.feature for f in d.findings if f.exceeded] == ["0.5x", "1.5x", "2.5x"]
        note = d.notes[0]
        assert note.startswith("baseline-mismatch:") and "0.50" in note
        assert "Commission a baseline" in note and "/api/v1/assets/twin#1/commission" in note and "calibrate" in note
        out = d.to_dict()
        assert out["verdict"] == "baseline-mismatch" and out["fit"]["fits"] is False
        assert {"verdict", "conditions", "warning_codes"} <= set(out)

    def test_the_old_verdict_without_the_check(self, baseline: Baseline) -> None:
        cfg = RuleConfig(fit_check=False)
        assert diagnose(features_of(engine_phasors(combustion=0.5)), baseline, rules=cfg).verdict == "misfire"
        assert RuleConfig.from_dict(cfg.to_dict()) == cfg

    def test_a_factor_the_bands_hold_fits(self, baseline: Baseline) -> None:
        d = diagnose(features_of(engine_phasors(combustion=1.0)), baseline)
        assert d.verdict == "normal" and d.fit is not None and d.fit.checked and d.fit.fits
        assert d.fit.side is None

    def test_one_order_alone_outside_is_no_common_factor(self, baseline: Baseline) -> None:
        z = engine_phasors()
        z[0.5] *= 0.6  # the 0.5x alone: not every engine order
        fit = check_fit(features_of(z), baseline.bands_at(30.0) or {})
        assert fit.fits and fit.side is None


class TestMisfireOnAFittingBaseline:
    """A misfire scales the half orders' magnitudes alike too (``|1 - m (1 -/+ i)/2|``), but
    breaks the 1x cancellation and turns 0.5x against 1.5x: its witnesses keep the fault verdict."""

    @pytest.mark.parametrize(("cyl", "m"), [(1, 1.0), (2, 1.0), (1, 0.5), (2, 0.5), (1, 0.75)])
    def test_misfire_stays_misfire(self, baseline: Baseline, cyl: int, m: float) -> None:
        z = engine_phasors(cyl1=1.0 - m if cyl == 1 else 1.0, cyl2=1.0 - m if cyl == 2 else 1.0)
        f = features_of(z)
        bands = baseline.bands_at(30.0)
        assert bands is not None
        # closed form: every half order scaled by |1 - m (1 -/+ i) / 2|, the same for all three
        scale = abs(1.0 - m * (1.0 - 1j) / 2.0)
        for n in (0.5, 1.5, 2.5):
            assert_allclose(abs(z[n]) / abs(engine_phasors()[n]), scale, rtol=1e-12)
        fit = check_fit(f, bands)
        assert fit.side == "below" and fit.fits
        # the order-referenced turn of the phasor sums is the closed form 4 (45° - atan(1 - m)), up to
        # the baseline's healthy phasor's own offset (the draws' imbalance: the healthy record's turn)
        offset = check_fit(features_of(engine_phasors()), bands).turn_deg
        assert fit.turn_deg is not None and offset is not None and offset < 1.0
        assert abs(fit.turn_deg - ideal_order_turn_deg(m)) <= offset + 1e-9
        assert fit.factor is not None and fit.turn_deg > turn_threshold_deg(fit.factor)
        for preset in ("paper", "sideband"):
            assert diagnose(f, baseline, rules=RULE_PRESETS[preset]).verdict == "misfire"

    def test_full_misfire_without_the_phase_still_has_its_1x_witness(self, baseline: Baseline) -> None:
        f = features_of(engine_phasors(cyl1=0.0))
        plain = Features(crank_hz=f.crank_hz, components=f.components, ripple_index=f.ripple_index,
                         indices={"sideband_index": 0.01})
        fit = check_fit(plain, baseline.bands_at(30.0) or {})
        # closed form: 1x = |z1_1x| (one cylinder), the healthy residual at most 4 % of it
        assert fit.turn_deg is None and fit.residual_ratio is not None and fit.residual_ratio > RESIDUAL_RISE
        assert fit.fits and diagnose(plain, baseline).verdict == "misfire"


class TestNotChecked:
    def test_fewer_than_two_half_orders(self, baseline: Baseline) -> None:
        f = Features(crank_hz=30.0, components={"0.5x": 10.0, "5fd": 1.0}, ripple_index=0.01)
        fit = check_fit(f, baseline.bands_at(30.0) or {})
        assert not fit.checked and fit.fits and "fewer than 2" in str(fit.reason)
        assert "not checked" in fit.evidence()

    @pytest.mark.parametrize("m", [0.1, 0.25, 0.5, 0.8, 1.0])
    def test_drop_of_a_misfire_inverts(self, m: float) -> None:
        # the half orders' ideal drop of a misfire m, |1 - m (1 - i) / 2|, read back as m
        assert_allclose(misfire_fraction_of_drop(abs(1.0 - m * (1.0 - 1j) / 2.0)), m, atol=1e-12)
        assert turn_threshold_deg(abs(1.0 - m * (1.0 - 1j) / 2.0)) == pytest.approx(
            TURN_FRACTION * ideal_order_turn_deg(max(m, 0.25)), abs=1e-9)

    def test_a_drop_no_misfire_makes_needs_a_full_turn(self) -> None:
        # below 1/sqrt(2) no misfire explains the drop: the threshold is that of a full misfire
        assert misfire_fraction_of_drop(0.5) == 1.0 and turn_threshold_deg(0.5) == TURN_FRACTION * 180.0
        assert misfire_fraction_of_drop(1.2) == 0.0

    def test_ideal_turn_closed_form(self) -> None:
        # m = 1: the half order turns by 45° (1 + i -> 1), the referenced phasor by 180°
        assert_allclose([ideal_order_turn_deg(0.0), ideal_order_turn_deg(1.0)], [0.0, 180.0], atol=1e-12)
        assert_allclose(ideal_order_turn_deg(0.5), 4.0 * (45.0 - math.degrees(math.atan(0.5))), rtol=1e-12)


#: Another machine's damping and inertia: a resonance factor per order (magnitude, phase in rad) on
#: the same cylinder torques. The half orders no longer move by one factor, 0.5x drops 30 % and its
#: phase against 1.5x turns, and no cylinder has lost combustion.
RESHAPE = {0.5: (0.70, 0.35), 1.0: (1.15, -0.3), 1.5: (1.08, -0.1), 2.0: (1.0, 0.0), 2.5: (0.9, 0.2)}


def reshaped(z: dict[float, complex]) -> dict[float, complex]:
    return {n: v * RESHAPE[n][0] * cmath.exp(1j * RESHAPE[n][1]) for n, v in z.items()}


class TestReshapedResponse:
    """A healthy machine whose response is reshaped, not scaled, judged by a baseline not of it."""

    def test_a_reshaped_healthy_machine_gets_no_fault_verdict(self, baseline: Baseline) -> None:
        f = features_of(reshaped(engine_phasors()))
        # closed form: 0.5x at 0.70 of the healthy sum, 1.5x at 1.08, so not every order below its band
        assert_allclose(f.value("0.5x") / abs(engine_phasors()[0.5]), 0.70, rtol=1e-12)
        bands = baseline.bands_at(30.0)
        assert bands is not None and check_fit(f, bands).side is None
        for preset in ("paper", "sideband"):
            d = diagnose(f, baseline, rules=RULE_PRESETS[preset])
            assert d.verdict == "baseline-mismatch", (preset, d.verdict)
            assert d.fit is not None and d.fit.signature is not None and "1x" in d.fit.signature
            assert "from-recordings" in d.notes[0] and d.cylinder is None
            # the misfire rule's own findings stay as evidence beside the fit check's
            assert any(x.rule == "misfire" and x.exceeded for x in d.findings)

    @pytest.mark.parametrize(("cyl", "m"), [(1, 1.0), (2, 1.0), (1, 0.5)])
    def test_a_misfire_on_the_reshaped_machine_keeps_its_verdict(self, baseline: Baseline, cyl: int,
                                                                  m: float) -> None:
        z = reshaped(engine_phasors(cyl1=1.0 - m if cyl == 1 else 1.0, cyl2=1.0 - m if cyl == 2 else 1.0))
        f = features_of(z)
        # closed form: 1x = m |R_1| a_1 (one cylinder's share uncancelled), far above the healthy residual
        assert_allclose(f.value("1x"), m * RESHAPE[1.0][0] * AMPLITUDE[1.0], rtol=1e-12)
        d = diagnose(f, baseline, rules=RULE_PRESETS["sideband"])
        assert d.verdict == "misfire" and d.fit is not None and d.fit.signature is None

    def test_a_baseline_of_the_machine_itself_is_not_asked_for_the_signature(self, baseline: Baseline) -> None:
        from diagnostics.fit_check import of_this_machine

        own = Baseline(asset=baseline.asset, sensor=baseline.sensor, grid=baseline.grid,
                       provenance=Provenance(source="recordings", created_at="2026-12-24T00:00:00Z"))
        assert of_this_machine(own) and not of_this_machine(baseline)
        d = diagnose(features_of(reshaped(engine_phasors())), own, rules=RULE_PRESETS["paper"])
        assert d.verdict == "misfire"  # its own bands: a 30 % drop of 0.5x is a change of this machine


def fleet_draws(n: int = 40, seed: int = 11) -> list[Features]:
    """Healthy records of the twin as a fleet-wide simulated baseline holds them: combustion within ±15 %,
    the cylinders' imbalance within ±25 %, so the bands are wide (the 1x residual's most)."""
    return twin_draws(n, seed, 0.15, 0.25)


class TestEvidenceDecidesTheWitness:
    """Against a baseline not of this machine the 1x witness a misfire verdict needs follows the half
    orders' evidence: where they move as one misfire moves them (the baseline fits), 1x beyond its band's
    scaled edge is enough; where they show what no misfire does, it must rise to RESIDUAL_RISE times it."""

    @pytest.fixture
    def fleet(self) -> Baseline:
        return baseline_of(fleet_draws())

    @staticmethod
    def half_misfire_against_its_own_imbalance() -> dict[float, complex]:
        # a day of 8 % more combustion, the machine's own imbalance +20 % (cylinder 1 stronger), then
        # cylinder 1 loses half its combustion
        return engine_phasors(combustion=1.08, cyl1=(1.0 + 0.1) * 0.5, cyl2=1.0 - 0.1)

    def test_a_half_misfire_on_a_fitting_baseline_needs_only_1x_beyond_its_band(self, fleet: Baseline) -> None:
        z = self.half_misfire_against_its_own_imbalance()
        f = features_of(z)
        bands = fleet.bands_at(30.0)
        assert bands is not None
        # closed form: every half order at 1.08 |0.55 + 0.9 i| / |1 + i|, 1x at 1.08 |0.55 - 0.9| a_1
        scale = 1.08 * abs(0.55 + 0.9j) / abs(1.0 + 1.0j)
        for n in (0.5, 1.5, 2.5):
            assert_allclose(abs(z[n]) / abs(engine_phasors()[n]), scale, rtol=1e-12)
        assert_allclose(f.value("1x"), 1.08 * 0.35 * AMPLITUDE[1.0], rtol=1e-12)
        fit = check_fit(f, bands)
        assert fit.fits and fit.side is None, fit  # within the wide bands' margins: the turn fires the rule
        assert fit.mismatch == () and fit.coherence is not None and fit.coherence < 0.5
        # the imbalance opposing the misfire keeps 1x between the band's scaled edge and twice it
        assert fit.residual_ratio is not None and RESIDUAL_EDGE < fit.residual_ratio < RESIDUAL_RISE
        d = diagnose(f, fleet, rules=RULE_PRESETS["sideband"])
        assert d.verdict == "misfire" and d.fit is not None and d.fit.signature is None

    def test_the_same_misfire_with_a_half_order_above_its_band_needs_the_full_rise(self, fleet: Baseline) -> None:
        z = self.half_misfire_against_its_own_imbalance()
        z[2.5] *= 1.8  # another machine's resonance near 2.5x: no misfire raises a half order
        f = features_of(z)
        fit = check_fit(f, fleet.bands_at(30.0) or {})
        assert any(e.startswith("2.5x above its band") for e in fit.mismatch), fit.mismatch
        assert fit.residual_needed == RESIDUAL_RISE
        d = diagnose(f, fleet, rules=RULE_PRESETS["sideband"])
        assert d.verdict == "baseline-mismatch" and d.fit is not None
        assert d.fit.signature is not None and "2.5x above its band" in d.fit.signature

    def test_a_drop_deeper_than_a_full_misfire_is_evidence(self, fleet: Baseline) -> None:
        # 0.6 times the combustion: every half order at 0.6 of the reference's (closed form), below 1/sqrt(2)
        f = features_of(engine_phasors(combustion=0.6))
        bands = fleet.bands_at(30.0) or {}
        fit = check_fit(f, bands)
        expected = math.exp(np.mean([math.log(0.6 * abs(engine_phasors()[n]) / bands[label(n)].mean)
                                     for n in (0.5, 1.5, 2.5)]))
        assert_allclose(fit.factor or 0.0, expected, rtol=1e-12)
        assert fit.factor is not None and fit.factor < FULL_MISFIRE_DROP
        assert not fit.fits and any("below a full misfire's" in e for e in fit.mismatch)
        assert diagnose(f, fleet).verdict == "baseline-mismatch"

    def test_the_reshaped_machine_shows_its_half_orders_apart(self, baseline: Baseline) -> None:
        # RESHAPE moves 0.5x by 0.70 and 1.5x by 1.08: far apart in their bands' ±3 % half-widths
        fit = check_fit(features_of(reshaped(engine_phasors())), baseline.bands_at(30.0) or {})
        assert fit.coherence is not None and fit.coherence > COHERENCE_LIMIT and fit.mismatch


class TestCylinderDifferenceOnACommissionedBaseline:
    """Against a baseline of the machine's own records (tolerance intervals, which hold its own imbalance)
    a 1x beyond its interval is reported as cylinder imbalance again, graded from the 0.5x turn against 1.5x."""

    @pytest.fixture
    def own(self) -> Baseline:
        from diagnostics import ToleranceSpec, baseline_from_features

        return baseline_from_features(healthy_draws(8, seed=21), asset="twin#1", sensor="driven-encoder",
                                      grid_hz=[30.0], tolerance=ToleranceSpec(), speed_correction=False,
                                      provenance=Provenance(source="recordings", created_at="2026-12-24T00:00:00Z"))

    @staticmethod
    def graded(note: str) -> float:
        import re

        match = re.search(r"cylinder difference graded (\d+)%", note)
        assert match is not None, note
        return int(match.group(1)) / 100.0

    def test_a_compensated_imbalance_is_graded(self, own: Baseline) -> None:
        # one cylinder short of fuel, the governor refuelling the other: 1.15 and 0.85 of the healthy
        d = diagnose(features_of(engine_phasors(cyl1=1.15, cyl2=0.85)), own, rules=RULE_PRESETS["sideband"])
        assert own.tolerance_intervals and "cylinder-imbalance" in d.conditions, d
        note = next(n for n in d.notes if n.startswith("cylinder imbalance"))
        # closed form: the cylinders' ratio 0.85 / 1.15 turns the referenced 0.5x by 4 (45° - atan(ratio)),
        # which grades back to 1 - ratio (to the percent, the healthy draws' own phasor offset aside)
        assert abs(self.graded(note) - (1.0 - 0.85 / 1.15)) <= 0.011
        assert "kept their level" in note  # |1.15 + 0.85 i| / |1 + i| = 1.011: no drop

    def test_a_half_misfire_is_graded_and_keeps_its_verdict(self, own: Baseline) -> None:
        d = diagnose(features_of(engine_phasors(cyl1=0.5)), own, rules=RULE_PRESETS["sideband"])
        assert d.verdict == "misfire" and "cylinder-imbalance" in d.conditions
        note = next(n for n in d.notes if n.startswith("cylinder imbalance"))
        assert abs(self.graded(note) - 0.5) <= 0.011 and "fell below their intervals" in note

    def test_a_simulated_baseline_keeps_the_misfire_apart(self, baseline: Baseline) -> None:
        # bands of other machines' imbalance: a half misfire is the misfire's, not reported as imbalance too
        d = diagnose(features_of(engine_phasors(cyl1=0.5)), baseline, rules=RULE_PRESETS["sideband"])
        assert d.verdict == "misfire" and "cylinder-imbalance" not in d.conditions

"""Tests of diagnostics.explain: the sentences say what the rules did, with the numbers of the findings.

The baseline and features are those of ``tests/diagnostics/test_rules.py`` and the thresholds come from
the documented margins there (misfire below 97.5 deg/s at 20 Hz, 5fd above 2.05 deg/s, the ripple index
above 0.0055): the sentences must quote them and say which rule they fed.
"""

from __future__ import annotations

from diagnostics.explain import explain, explain_plain, severity_words
from diagnostics.findings import Margin, check_band
from diagnostics.orders import SpeedStatistics
from diagnostics.rules import Diagnosis, diagnose
from tests.diagnostics.test_rules import CRACK_20, MISFIRE_20, RIPPLE_20, band, feats, make_baseline


def _sentence(d: Diagnosis, feature: str) -> str:
    return next(s for f, s in zip(d.findings, d.explanation[1:], strict=True) if f.feature == feature)


class TestFindingSentences:
    def test_one_sentence_per_finding_after_the_verdict(self) -> None:
        d = diagnose(feats(), make_baseline())
        assert len(d.explanation) == 1 + len(d.findings)
        assert d.explanation[0] == "Normal at 20 Hz crank speed: no fault rule fired."

    def test_misfire_quotes_its_threshold_and_band(self) -> None:
        d = diagnose(feats(half=90.0), make_baseline())
        assert d.verdict == "misfire"
        assert _sentence(d, "0.5x") == (f"0.5x is 90 deg/s, below its alarm threshold {MISFIRE_20:g} deg/s "
                                        "(normal 100–110 deg/s): the misfire rule fired on it.")
        assert d.explanation[0].startswith("Misfire at 20 Hz crank speed, from 0.5x")

    def test_a_crack_component_alone_says_the_ripple_index_was_missing(self) -> None:
        d = diagnose(feats(fd5=3.0, ripple=0.001), make_baseline())
        assert d.verdict == "normal"
        s = _sentence(d, "5fd")
        assert s.startswith(f"5fd is 3 deg/s, above its alarm threshold {CRACK_20:.4g} deg/s")
        assert s.endswith(f"but the crack rule also needs the ripple index above its threshold, and it is not "
                          f"(0.001 against {RIPPLE_20:.4g}): no crack verdict.")
        assert "1 check beyond threshold did not make a fault verdict" in d.explanation[0]

    def test_both_crack_features_fire(self) -> None:
        d = diagnose(feats(fd5=3.0, ripple=0.01), make_baseline())
        assert d.verdict == "crack"
        assert _sentence(d, "5fd").endswith("the crack rule fired on it.")
        assert _sentence(d, "ripple_index").endswith("the crack rule fired on it.")
        assert d.explanation[0] == "Crack at 20 Hz crank speed, from 5fd, the ripple index."

    def test_no_baseline_says_why(self) -> None:
        d = diagnose(feats(crank_hz=50.0), make_baseline())
        assert d.explanation == ("No verdict (no-baseline): crank speed 50.000 Hz is outside the baseline's "
                                 "range 20.000–40.000 Hz.",)

    def test_a_crack_not_assessable_under_a_normal_verdict_says_so(self) -> None:
        row = check_band("crack", "5fd", 3.0, band(1.8, 2.0), Margin(0.25, 0.02), "above")
        note = "crack: not assessable: the healthy machine's own spread hides it"
        d = Diagnosis(verdict="normal", crank_hz=20.0, findings=(row,), conditions=("crack-not-assessable",),
                      notes=(note,), crack_assessable=False)
        assert d.explanation[1].endswith("crack rule exceeded, but not assessable at this speed: the healthy "
                                         "machine's own spread hides it; so it gives no crack verdict.")

    def test_a_stored_form_without_the_key_gets_the_same_sentences(self) -> None:
        d = diagnose(feats(half=90.0, fd5=3.0), make_baseline())
        stored = {k: v for k, v in d.to_dict().items() if k != "explanation"}
        assert explain_plain(stored) == d.explanation == explain(d)
        assert explain_plain({"verdict": "normal", "findings": [{"rule": "misfire"}]}) == ()


class TestSeverityWords:
    def test_misfire_fraction_in_percent(self) -> None:
        est = {"misfire_fraction": 0.5, "measure": "ratio_to_normal", "x": 0.8, "clamped": None}
        assert severity_words(est, "0.5x") == ("severity: a misfire of about 50 % of one cylinder’s combustion "
                                               "(0.5x at 0.8 of its normal mean)")

    def test_crack_with_depth_and_the_table_end(self) -> None:
        words = severity_words({"stiffness_ratio": 0.25, "measure": "value", "x": 9.0, "clamped": "above-table",
                                "depth_mm": 12.0}, "5fd")
        assert words == ("severity: an open-crack stiffness ratio K_open/Kd0 of about 0.25, a slant crack about 12 mm "
                         "deep (5fd at 9 deg/s; beyond the simulated severity table, so the table's end)")

    def test_none_and_nothing_named(self) -> None:
        assert severity_words(None, "0.5x") is None
        assert severity_words({"measure": "value", "x": 1.0}, "0.5x") is None


class TestCaveats:
    def _stats(self, steady: bool, trend: str) -> SpeedStatistics:
        return SpeedStatistics(mean_hz=28.0, min_hz=20.0, max_hz=36.0, drift=0.5, wander_rms=0.01,
                               range=16.0 / 28.0, steady=steady, trend=trend, start_s=0.5, end_s=9.5)

    def test_steady_has_none(self) -> None:
        assert self._stats(True, "steady").caveats == ()

    def test_run_up_run_down_and_varying(self) -> None:
        (up,) = self._stats(False, "run-up").caveats
        assert up.startswith("run-up: the crank speed rose from 20 to 36 Hz (57 % of its mean 28 Hz; steady is "
                             "within 4 %), so this is an order-domain verdict, not a steady-state one")
        (down,) = self._stats(False, "run-down").caveats
        assert down.startswith("run-down: the crank speed fell from 36 to 20 Hz")
        (varying,) = self._stats(False, "varying").caveats
        assert varying.startswith("speed not steady: the crank speed varied between 20 and 36 Hz")

    def test_the_diagnosis_carries_the_features_caveats(self) -> None:
        f = feats()
        caveated = type(f)(crank_hz=f.crank_hz, components=f.components, ripple_index=f.ripple_index,
                           caveats=self._stats(False, "run-up").caveats)
        d = diagnose(caveated, make_baseline())
        assert d.verdict == "normal" and d.caveats == caveated.caveats
        assert d.to_dict()["caveats"] == list(caveated.caveats)
        assert diagnose(feats(), make_baseline()).to_dict()["caveats"] == []

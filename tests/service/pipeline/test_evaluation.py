"""The evaluation's crack evidence on constructed diagnoses (known medians)."""

from __future__ import annotations

import pytest

from diagnostics.baseline import Band
from diagnostics.rules import Diagnosis, Finding
from service.pipeline.evaluation import Case, crack_evidence
from service.pipeline.simulated import VariantSpec
from simulator.presets import load_parameter_set
from simulator.response import Condition

PARAMS = load_parameter_set("paper")
BAND = Band(min=0.0, max=0.004, mean=0.002, std=0.001, count=20)


def _case(truth: str, group: str, in_grid: bool = True) -> Case:
    return Case(spec=VariantSpec(Condition(25.0), PARAMS, 0.0, 0), truth=truth, group=group, in_grid=in_grid)


def _diagnosis(value: float, threshold: float) -> Diagnosis:
    crack = Finding(rule="crack", feature="sideband_index", value=value, band=BAND, margin=threshold - BAND.max,
                    threshold=threshold, direction="above", exceeded=value > threshold)
    misfire = Finding(rule="misfire", feature="0.5x", value=100.0, band=Band(90.0, 110.0, 100.0, 5.0, 20),
                      margin=5.0, threshold=85.0, direction="below", exceeded=False)
    return Diagnosis(verdict="normal", crank_hz=25.0, findings=(misfire, crack))


def test_medians_per_group_leave_out_misfires_and_outside_grid():
    diagnoses = [(_case("normal", "normal"), _diagnosis(v, 0.006)) for v in (0.001, 0.002, 0.004)]
    diagnoses += [(_case("crack", "crack ratio 0.5"), _diagnosis(v, t)) for v, t in ((0.007, 0.005), (0.009, 0.007))]
    diagnoses += [(_case("misfire", "misfire 1"), _diagnosis(0.5, 0.006)),
                  (_case("normal", "outside grid", in_grid=False), _diagnosis(0.5, 0.006))]
    ev = crack_evidence(diagnoses)
    assert list(ev) == ["sideband_index"]
    assert ev["sideband_index"]["normal"] == {"median": 0.002, "threshold_median": 0.006, "cases": 3}
    assert ev["sideband_index"]["crack ratio 0.5"] == pytest.approx({"median": 0.008, "threshold_median": 0.006,
                                                                      "cases": 2})
    assert set(ev["sideband_index"]) == {"normal", "crack ratio 0.5"}


@pytest.mark.parametrize("n", [10, 60, 300])
def test_upper_bound_of_no_alarms_is_the_closed_form(n: int) -> None:
    from service.pipeline.evaluation import upper_bound_95

    # P(0 alarms | p) = (1 - p)^n = 0.05  ->  p = 1 - 0.05^(1/n)  (about 3/n)
    assert upper_bound_95(0, n) == pytest.approx(1.0 - 0.05 ** (1.0 / n), rel=1e-9)
    assert upper_bound_95(0, 300) < 0.01 < upper_bound_95(0, 250)


@pytest.mark.parametrize(("found", "n"), [(20, 20), (300, 300), (38, 40)])
def test_lower_bound_of_detection_leaves_five_percent_above(found: int, n: int) -> None:
    from math import comb

    from service.pipeline.evaluation import lower_bound_95

    p = lower_bound_95(found, n)
    assert p is not None
    # at the bound, finding `found` or more has probability 0.05 (binomial sum, written out)
    tail = sum(comb(n, k) * p**k * (1 - p) ** (n - k) for k in range(found, n + 1))
    assert tail == pytest.approx(0.05, rel=1e-6)
    if found == n:  # n of n: p^n = 0.05
        assert p == pytest.approx(0.05 ** (1.0 / n), rel=1e-9)
    assert lower_bound_95(300, 300) > 0.99 > lower_bound_95(250, 250)


def test_upper_bound_with_alarms_leaves_five_percent_below() -> None:
    from math import comb

    from service.pipeline.evaluation import upper_bound_95

    for k, n in ((1, 40), (3, 100)):
        p = upper_bound_95(k, n)
        assert p is not None
        # at the bound, seeing k or fewer alarms has probability 0.05 (binomial sum, written out)
        assert sum(comb(n, j) * p**j * (1 - p) ** (n - j) for j in range(k + 1)) == pytest.approx(0.05, rel=1e-6)
    assert upper_bound_95(0, 0) is None and upper_bound_95(5, 5) == 1.0


def test_held_out_set_sizes() -> None:
    from service.pipeline.evaluation import (
        IMPERFECTION_MAGNITUDES,
        MISFIRE_FRACTIONS,
        SINGLE_IMPERFECTIONS,
        heldout_cases,
    )

    cases = heldout_cases("driven-encoder", seed=5, normals=2, repeats=1, inside_hz=(25.0, 33.0), outside_hz=(),
                          single_imperfections=3, misfire_repeats=4)
    groups = {c.group for c in cases}
    for name in SINGLE_IMPERFECTIONS:
        for mag in IMPERFECTION_MAGNITUDES:
            assert sum(c.group == f"imperfection {name} {mag:g}" for c in cases) == 2 * 3
    misfires = [c for c in cases if c.truth == "misfire"]
    assert len(misfires) == 2 * 4 * len(MISFIRE_FRACTIONS)
    assert sum(c.spec.condition.misfire_cylinder == 2 for c in misfires) == len(misfires) // 2
    assert sum(c.group == "normal" for c in cases) == 4 and "crack ratio 0.5" in groups


def test_without_cycle_reference_drops_only_the_phasor() -> None:
    from diagnostics.features import Features
    from service.pipeline.evaluation import without_cycle_reference

    f = Features(crank_hz=25.0, components={"0.5x": 50.0}, ripple_index=0.0,
                 indices={"sideband_index": 0.01, "0.5x_cycle_re": 30.0, "0.5x_cycle_im": -20.0})
    assert without_cycle_reference(f).indices == {"sideband_index": 0.01}
    assert without_cycle_reference(f).components == f.components

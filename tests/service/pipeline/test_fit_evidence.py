"""What a misfire verdict needs against the shipped reference baseline follows the fit check's
evidence, not the baseline's source: the reference machine, which that baseline describes, keeps
its half misfires; a machine with 0.6 times the reference's gas torque is never silently called
a fault.

Independent truth: the machines are drawn here — the ``paper`` parameter set the shipped
baseline was simulated from, with its own healthy imperfections drawn per record, and the same
set with ``pressure.scale`` times 0.6 — and the faults are the simulator's own
(``Condition(misfire_cylinder, misfire_fraction)``). Physics: a half misfire scales every half
order by the same ``|1 - 0.5 (1 -/+ i) / 2| = 0.79`` and raises the 1x cancellation residual
(docs/diagnosis.md); a machine with 0.6 times the combustion drops every half order below what
a full misfire makes (``1/sqrt(2)``), which no fault does.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np

from diagnostics import FAULT_VERDICTS, Baseline, Diagnosis, DiagnosticsWarning, diagnose, rule_preset
from service.pipeline.evaluation import without_cycle_reference
from service.pipeline.simulated import VariantSpec, healthy_imperfections, simulate_features
from simulator import Condition, load_parameter_set

SENSOR = "driven-encoder"


def _judge(specs: list[VariantSpec], baseline: Baseline) -> list[Diagnosis]:
    out = []
    for _, feats in simulate_features(specs, SENSOR, duration_s=10.0, workers=1):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DiagnosticsWarning)
            out.append(diagnose(without_cycle_reference(feats), baseline, rules=rule_preset("sideband")))
    return out


def _specs(scale: float, runs: list[tuple[float, dict[str, float]]], seed: int) -> list[VariantSpec]:
    base = load_parameter_set("paper")
    params = dataclasses.replace(base, pressure=dataclasses.replace(base.pressure, scale=base.pressure.scale * scale))
    rng = np.random.default_rng([seed, 19])
    return [VariantSpec(Condition(speed, imperfections=healthy_imperfections(rng), **fault), params,
                        float(rng.uniform(0.0, 0.05)), int(rng.integers(2**31)))
            for speed, fault in runs]


def test_the_reference_machine_keeps_its_half_misfires(reference: Baseline) -> None:
    runs = [(speed, {"misfire_cylinder": cyl, "misfire_fraction": 0.5}) for speed in (26.0, 34.0) for cyl in (1, 2)]
    diagnoses = _judge(_specs(1.0, [*runs, (30.0, {}), (30.0, {})], seed=5), reference)
    misfires, healthy = diagnoses[:4], diagnoses[4:]
    assert [d.verdict for d in misfires] == ["misfire"] * 4, [(d.verdict, d.reason) for d in misfires]
    for d in misfires:
        # the baseline fits: the half orders move as one misfire moves them, so no evidence of a mismatch
        assert d.fit is not None and d.fit.checked and not d.fit.mismatch, d.fit
    assert [d.verdict for d in healthy] == ["normal"] * 2


def test_a_machine_with_less_gas_torque_is_not_silently_a_misfire(reference: Baseline) -> None:
    runs = [(speed, {}) for speed in (22.0, 26.0, 30.0, 34.0, 38.0)]
    for d in _judge(_specs(0.6, runs, seed=6), reference):
        assert d.verdict not in FAULT_VERDICTS, (d.verdict, d.reason)
        assert d.verdict == "baseline-mismatch" and d.fit is not None and d.fit.factor is not None, d.reason
        # its half orders fall by about the gas-torque scale, to a full misfire's drop or below
        assert d.fit.factor < 0.75 and d.fit.side == "below"

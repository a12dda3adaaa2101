"""Identification of the unknown gearbox parameters against Table 5."""

import pytest

from simulator.identify import IDENTIFIED, consistency_checks, identify
from simulator.parameters import DrivetrainParameters


def test_consistency_checks_name_the_impossible_row():
    checks = consistency_checks(km_ratio=1.80)
    bad = [c for c in checks if not c.consistent]
    assert [(c.system, c.mode) for c in bad] == [("gearbox", 4)]
    assert "2.291" in bad[0].reason
    # With a mesh stiffness spread as wide as that row needs, only the Rayleigh bound remains.
    wide = [c for c in consistency_checks(km_ratio=2.5) if not c.consistent]
    assert "Rayleigh" in wide[0].reason and "Km_max" not in wide[0].reason


def test_identification_recovers_stored_values_from_a_perturbed_start():
    base = DrivetrainParameters()
    start = {k: base.get(k) * f for k, f in zip(IDENTIFIED, [1.3, 0.8, 1.2, 0.85, 1.25, 0.9], strict=True)}
    result = identify(base, starts=1, x0=start)
    for key in IDENTIFIED:
        # Ip and Ig trade off against each other (weakest direction), so allow 5 % there.
        rel = 0.05 if key in ("gearbox.Ip", "gearbox.Ig") else 0.01
        assert result.values[key] == pytest.approx(base.get(key), rel=rel), key
    weak = result.weakest_direction
    assert abs(weak["gearbox.Ip"]) > 0.5 and abs(weak["gearbox.Ig"]) > 0.5
    for rows in result.errors.values():
        for r in rows:
            if (r["mode"], rows is result.errors["gearbox"]) != (4, True):
                assert abs(r["min_error"]) < 0.01 and abs(r["max_error"]) < 0.01
    applied = result.apply(base)
    assert applied.source("gearbox.Kc").startswith("identified")

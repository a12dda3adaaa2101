"""Natural frequencies against the paper's Table 5.

Literature tier (Wu et al. 2022, Table 5): the crankshaft rows follow from
Tables 1-2 alone and must reproduce to < 0.1 %. The gearbox and coupled rows
depend on the identified parameters and must reproduce to < 1 %, except rows
shown inconsistent by simulator.identify.consistency_checks (each listed
with its reason).
"""

import math

import numpy as np
import pytest

from simulator.assembly import DrivetrainModel
from simulator.identify import PAPER_TABLE5, consistency_checks
from simulator.modal import modal_analysis, natural_frequencies
from simulator.parameters import DrivetrainParameters


@pytest.fixture(scope="module")
def model():
    return DrivetrainModel(DrivetrainParameters())


@pytest.fixture(scope="module")
def result(model):
    return modal_analysis(model)


def test_two_dof_closed_form():
    k, m1, m2 = 1000.0, 2.0, 3.0
    f = natural_frequencies(np.array([m1, m2]), np.array([[k, -k], [-k, k]]))
    assert f[0] == 0.0
    assert f[1] == pytest.approx(math.sqrt(k * (1 / m1 + 1 / m2)) / (2 * math.pi), rel=1e-12)


def test_rigid_mode_first_and_ascending(result):
    for system in ("crankshaft", "gearbox", "coupled"):
        modes = getattr(result, system)
        assert modes[0].min_hz == 0.0 and modes[0].max_hz == 0.0
        assert [m.mode for m in modes] == list(range(1, len(modes) + 1))
        mins = [m.min_hz for m in modes]
        assert mins == sorted(mins)
        assert all(m.min_hz <= m.max_hz for m in modes)


def test_crankshaft_rows_within_0p1_percent(result):
    for (lo, hi), m in zip(PAPER_TABLE5["crankshaft"], result.crankshaft[1:], strict=True):
        assert m.min_hz == pytest.approx(lo, rel=1e-3)
        assert m.max_hz == pytest.approx(hi, rel=1e-3)


def test_gearbox_and_coupled_rows_within_1_percent_except_inconsistent(model, result):
    checks = {(c.system, c.mode): c for c in consistency_checks(model.mesh.max / model.mesh.min)}
    inconsistent = [k for k, c in checks.items() if not c.consistent]
    assert inconsistent == [("gearbox", 4)]
    assert "Rayleigh" in checks[("gearbox", 4)].reason
    for system in ("gearbox", "coupled"):
        for (lo, hi), m in zip(PAPER_TABLE5[system], getattr(result, system)[1:], strict=True):
            if checks[(system, m.mode)].consistent:
                assert m.min_hz == pytest.approx(lo, rel=1e-2), (system, m.mode)
                assert m.max_hz == pytest.approx(hi, rel=1e-2), (system, m.mode)


def test_rayleigh_bound_holds_in_the_model(result):
    # The bound used to reject the paper's gearbox mesh row holds for the model itself.
    assert result.coupled[-1].max_hz >= result.gearbox[-1].max_hz


def test_spread_bounded_by_mesh_stiffness_spread(model, result):
    bound = math.sqrt(model.mesh.max / model.mesh.min)
    for m in result.gearbox[1:] + result.coupled[1:]:
        assert m.max_hz / m.min_hz <= bound * (1 + 1e-9)


def test_gearbox_modes_constant_when_mesh_stiffness_constant(model):
    from simulator.mesh import MeshStiffness

    flat = MeshStiffness(np.array([0.0, 0.5]), np.full(2, model.mesh.mean), model.mesh.contact_ratio,
                         np.array([1, 2]))
    m2 = DrivetrainModel(model.params)
    m2.mesh = flat
    r = modal_analysis(m2)
    for m in r.gearbox:
        assert m.max_hz - m.min_hz < 1e-9 * max(m.max_hz, 1.0)

"""Time-domain response under normal, misfire and crack conditions.

Literature tier: the shipped ``paper`` parameter set reproduces the normal
0.5x rows of Table 7 (Wu et al. 2022) within 10 % (it was calibrated on
them); the misfire rows are predictions, checked against the paper with the
paper's own definition of misfire (gas torque removed) within 10 %.
Physics tier: misfire lowers 0.5x, a crack raises the driven shaft's
n f_driven lines and its high-frequency ripple, convergence in dt.
"""

import itertools

import numpy as np
import pytest
from scipy.signal import butter, sosfiltfilt

from diagnostics.components import read_components
from simulator.calibrate import PAPER_TABLE7
from simulator.errors import ConditionError
from simulator.presets import load_parameter_set
from simulator.response import Condition, Response, simulate, simulate_many


@pytest.fixture(scope="module")
def paper():
    return load_parameter_set("paper")


@pytest.fixture(scope="module")
def runs(paper):
    conds = [Condition(s) for s in (20.0, 40.0)]
    conds += [Condition(s, misfire_cylinder=1, gas_model="no-gas") for s in (20.0, 40.0)]
    conds += [Condition(20.0, misfire_cylinder=1)]
    conds += [Condition(20.0, crack_stiffness_ratio=0.5)]
    return dict(zip(["n20", "n40", "m20", "m40", "m20_motored", "c20"], simulate_many(paper, conds), strict=True))


def amp(r: Response, node: str, order: float) -> float:
    return r.component_amplitude(node, order * r.speed_hz)


class TestTable7:
    @pytest.mark.parametrize(("key", "speed"), [("n20", 20.0), ("n40", 40.0)])
    def test_normal_half_order_within_10_percent(self, runs, key, speed):
        for node in ("flywheel", "driven"):
            assert amp(runs[key], node, 0.5) == pytest.approx(PAPER_TABLE7["normal"][speed][node]["0.5x"], rel=0.10)

    @pytest.mark.parametrize(("key", "speed"), [("m20", 20.0), ("m40", 40.0)])
    def test_misfire_prediction_with_the_papers_definition(self, runs, key, speed):
        for node in ("flywheel", "driven"):
            assert amp(runs[key], node, 0.5) == pytest.approx(PAPER_TABLE7["misfire"][speed][node]["0.5x"], rel=0.10)

    def test_steady_state_is_checked(self, runs):
        for r in runs.values():
            assert max(r.steady_state.values()) < 0.01


class TestConditions:
    def test_misfire_lowers_half_order_at_both_nodes(self, runs):
        for key in ("m20", "m20_motored"):
            for node in ("flywheel", "driven"):
                assert amp(runs[key], node, 0.5) < 0.85 * amp(runs["n20"], node, 0.5)
        # A motored cylinder still compresses: its misfire is deeper than removing combustion's share only.
        assert amp(runs["m20_motored"], "flywheel", 0.5) < amp(runs["m20"], "flywheel", 0.5)

    def test_crack_raises_driven_shaft_lines_and_ripple_more_than_flywheel(self, runs):
        n, c = runs["n20"], runs["c20"]
        fd = n.driven_hz
        labels = ["1fd", "2fd", "3fd"]
        rise = {}
        for node in ("flywheel", "driven"):
            a_n = read_components(n.ias_deg_s(node), n.sample_rate_hz, 20.0)
            a_c = read_components(c.ias_deg_s(node), c.sample_rate_hz, 20.0)
            rise[node] = sum(a_c[k] - a_n[k] for k in labels)
        assert rise["driven"] > 0
        assert rise["driven"] > 5 * abs(rise["flywheel"])
        sos = butter(4, 200.0, btype="high", fs=n.sample_rate_hz, output="sos")
        ripple = {node: (np.std(sosfiltfilt(sos, c.ias_deg_s(node))) / np.std(sosfiltfilt(sos, n.ias_deg_s(node))))
                  for node in ("flywheel", "driven")}
        assert ripple["driven"] > 1.4
        assert abs(ripple["flywheel"] - 1.0) < 0.05
        assert fd == pytest.approx(20.0 * 22 / 47)
        assert 0.2 < c.metadata["crack_open_fraction"] < 0.8

    def test_five_fd_grows_monotonically_as_stiffness_ratio_falls(self, paper):
        ratios = [1.0, 0.5, 0.3, 0.1]
        rs = simulate_many(paper, [Condition(40.0, crack_stiffness_ratio=r) for r in ratios], duration_s=20.0)
        five = [read_components(r.ias_deg_s("driven"), r.sample_rate_hz, 40.0)["5fd"] for r in rs]
        assert all(b > a for a, b in itertools.pairwise(five)), five

    @pytest.mark.parametrize(
        "kwargs",
        [
            {"speed_hz": 5.0},
            {"speed_hz": 70.0},
            {"speed_hz": 20.0, "misfire_cylinder": 3},
            {"speed_hz": 20.0, "misfire_cylinder": 1, "misfire_fraction": 1.5},
            {"speed_hz": 20.0, "crack_depth_mm": 1.0, "crack_stiffness_ratio": 0.5},
            {"speed_hz": 20.0, "crack_stiffness_ratio": 0.0},
            {"speed_hz": 20.0, "gas_model": "other"},
        ],
    )
    def test_bad_conditions(self, kwargs):
        with pytest.raises(ConditionError):
            Condition(**kwargs)

    def test_labels(self):
        assert Condition(20.0).label == "normal"
        assert Condition(20.0, misfire_cylinder=1, crack_depth_mm=1.0).label == "misfire+crack"
        assert Condition(20.0, crack_stiffness_ratio=1.0).label == "normal"


class TestNumerics:
    def test_halving_dt_changes_amplitudes_by_less_than_one_percent(self, paper):
        cond = Condition(20.0, crack_stiffness_ratio=0.5)
        a = simulate(paper, cond, dt=1e-4, duration_s=6.0)
        b = simulate(paper, cond, dt=5e-5, duration_s=6.0)
        for node in ("flywheel", "driven"):
            ca = read_components(a.ias_deg_s(node), a.sample_rate_hz, 20.0)
            cb = read_components(b.ias_deg_s(node), b.sample_rate_hz, 20.0)
            for label, value in cb.items():
                if value > 1.0:  # components that carry signal
                    assert ca[label] == pytest.approx(value, rel=0.01), (node, label)

    def test_npz_round_trip(self, runs, tmp_path):
        r = runs["c20"]
        path = tmp_path / "run.npz"
        r.save(path)
        q = Response.load(path)
        np.testing.assert_array_equal(q.phi_dot, r.phi_dot)
        assert q.condition == r.condition and q.metadata == r.metadata
        assert q.speed_hz == r.speed_hz

    def test_load_rejects_other_files(self, tmp_path):
        path = tmp_path / "x.npz"
        np.savez(path, a=np.zeros(3))
        with pytest.raises(ConditionError, match="not a simulation result"):
            Response.load(path)

    def test_absolute_angles_advance_at_shaft_speed(self, runs):
        r = runs["n20"]
        for node, hz in (("flywheel", 20.0), ("driven", 20.0 * 22 / 47)):
            ang = r.absolute_angle(node)
            mean_speed = (ang[-1] - ang[0]) / (r.time_s[-1] - r.time_s[0]) / (2 * np.pi)
            assert mean_speed == pytest.approx(hz, rel=1e-3)
            np.testing.assert_allclose(np.degrees(np.gradient(ang, r.time_s))[10:-10] - np.degrees(2 * np.pi * hz),
                                       r.ias_deg_s(node)[10:-10], atol=2.0)

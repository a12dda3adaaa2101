"""Simulated baselines, severity tables and the evaluation of the rules.

End to end: simulate -> sensor trace file -> ``iasmon diagnose`` gives the
right verdict for normal, misfire and crack, against a baseline simulated
through the same sensor chain.
"""

import json

import pytest
from click.testing import CliRunner

from diagnostics.baseline import Baseline
from service.cli import app
from service.pipeline.evaluation import RULE_SETS, heldout_cases
from service.pipeline.simulated import simulate_baseline

runner = CliRunner()
SPEEDS = (20.0, 24.0)


@pytest.fixture(scope="module")
def small_baseline(tmp_path_factory):
    # the idealised machine's bands: the traces diagnosed below come from the idealised machine too
    # (with the healthy imperfections drawn in, a K 0.3 crack at 22 Hz hides in the bands: issue 12)
    bl = simulate_baseline(None, "driven-encoder", SPEEDS, variants=6, seed=11, duration_s=6.0, imperfections=False)
    path = tmp_path_factory.mktemp("bl") / "baseline.json"
    bl.save(path)
    return bl, path


def test_baseline_bands_provenance_and_severity(small_baseline):
    bl, path = small_baseline
    assert bl.grid_hz == SPEEDS
    assert bl.provenance.source == "simulation" and bl.provenance.seed == 11
    for g in bl.grid:
        for name in ("0.5x", "5fd", "ripple_index", "sideband_index"):
            band = g.bands[name]
            assert band.count == 6 and band.min <= band.mean <= band.max
    assert bl.bands_at(22.0) is not None and bl.bands_at(30.0) is None
    misfire = bl.severity.relation("misfire", "0.5x")
    assert misfire is not None and misfire.speeds_hz == SPEEDS
    est = bl.severity.estimate("misfire", "0.5x", 0.74 * bl.bands_at(20.0)["0.5x"].mean, 20.0,
                               normal_mean=bl.bands_at(20.0)["0.5x"].mean)
    assert est is not None and 0.5 < est["misfire_fraction"] < 1.0 + 1e-9
    assert bl.severity.crack_depth.depth_mm(1.0)[0] == 0.0
    assert Baseline.load(path).to_dict() == bl.to_dict()


def test_same_seed_same_baseline():
    a = simulate_baseline(None, "flywheel-pickup", (30.0,), variants=2, seed=5, duration_s=3.0, with_severity=False)
    b = simulate_baseline(None, "flywheel-pickup", (30.0,), variants=2, seed=5, duration_s=3.0, with_severity=False)
    c = simulate_baseline(None, "flywheel-pickup", (30.0,), variants=2, seed=6, duration_s=3.0, with_severity=False)
    strip = lambda bl: {**bl.to_dict(), "provenance": {**bl.to_dict()["provenance"], "created_at": None}}  # noqa: E731
    assert strip(a) == strip(b)
    assert strip(a)["grid"] != strip(c)["grid"]


@pytest.mark.parametrize(("args", "verdict"), [
    (["--condition", "normal"], "normal"),
    (["--condition", "misfire"], "misfire"),
    (["--condition", "crack", "--crack-stiffness-ratio", "0.3"], "crack"),
    (["--condition", "misfire+crack", "--crack-stiffness-ratio", "0.3"], "misfire+crack"),
])
def test_simulate_trace_diagnose_end_to_end(small_baseline, tmp_path, args, verdict):
    _, path = small_baseline
    trace = tmp_path / "t.wav"
    res = runner.invoke(app, ["simulate", "--speed-hz", "22", "--duration-s", "6", *args, "--seed", "99",
                              "--trace-out", str(trace), "--noise-v", "0.02", "--quiet"])
    assert res.exit_code == 0, res.stderr
    rules = tmp_path / "rules.json"
    rules.write_text(json.dumps(RULE_SETS["sideband"].to_dict()))  # the same as --rules sideband
    res = runner.invoke(app, ["diagnose", str(trace), "--baseline", str(path), "--rules", str(rules), "--json"])
    assert res.exit_code == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["verdict"] == verdict, out
    assert {f["rule"] for f in out["findings"]} == {"misfire", "crack", "imbalance"}  # the sideband rule's checks


def test_healthy_variants_draw_the_imperfections_within_their_ranges():
    from service.pipeline.simulated import HEALTHY_IMPERFECTIONS, normal_variants
    from simulator.presets import load_parameter_set

    specs = normal_variants(load_parameter_set("paper"), "driven-encoder", (20.0, 30.0), 10, seed=3)
    again = normal_variants(load_parameter_set("paper"), "driven-encoder", (20.0, 30.0), 10, seed=3)
    assert [s.condition for s in specs] == [s.condition for s in again]  # seeded
    for name, (lo, hi) in HEALTHY_IMPERFECTIONS.items():
        values = [getattr(s.condition.imperfections, name) for s in specs]
        assert all(lo <= v <= hi for v in values), name
        assert len(set(values)) == len(values), name  # drawn per variant
    assert all(s.condition.combustion_imbalance == 0.0 for s in specs)  # the imbalance is the imperfection's
    assert HEALTHY_IMPERFECTIONS["encoder_eccentricity_um"] == (0.0, 50.0)
    assert HEALTHY_IMPERFECTIONS["cylinder_imbalance"] == (-0.08, 0.08)
    ideal = normal_variants(load_parameter_set("paper"), "driven-encoder", (20.0,), 3, seed=3, imperfections=False)
    assert all(not s.condition.imperfections.active for s in ideal)


def test_imperfect_baseline_says_so_in_its_provenance():
    bl = simulate_baseline(None, "driven-encoder", (30.0,), variants=2, seed=4, duration_s=2.0, with_severity=False)
    imp = bl.provenance.parameters["imperfections"]
    assert imp["ranges"]["hole_error_deg"] == [0.0, 0.1] and imp["encoder_errors_in_synthesis"] is True
    assert "from-recordings" in bl.provenance.parameters["recommended"]


def test_heldout_set_is_labelled_and_disjoint_from_the_grid():
    cases = heldout_cases("driven-encoder", seed=3, normals=2, repeats=1, inside_hz=(22.0,), outside_hz=(17.0,))
    truths = {c.truth for c in cases}
    assert truths == {"normal", "misfire", "crack"}
    assert all(abs(c.spec.condition.speed_hz - 22.0) < 0.2 for c in cases if c.in_grid)
    assert any(not c.in_grid for c in cases)
    assert len({c.spec.seed for c in cases}) == len(cases)


def test_bad_arguments():
    with pytest.raises(ValueError, match="sensor"):
        simulate_baseline(None, "laser", (20.0,), 3, 0)
    with pytest.raises(ValueError, match="variants"):
        simulate_baseline(None, "driven-encoder", (20.0,), 1, 0)
    res = runner.invoke(app, ["baseline", "simulate", "--out", "/tmp/x.json", "--speeds-hz", "5,8"])
    assert res.exit_code == 2 and "10-60" in res.stderr


def test_heldout_real_machines_draw_their_own_imperfections_and_one_at_a_time():
    from service.pipeline.evaluation import IMPERFECTION_MAGNITUDES, SINGLE_IMPERFECTIONS
    from service.pipeline.simulated import HEALTHY_IMPERFECTIONS, normal_variants
    from simulator.presets import load_parameter_set

    cases = heldout_cases("driven-encoder", seed=3, normals=2, repeats=1, inside_hz=(22.0,), outside_hz=())
    singles = [c for c in cases if c.group.startswith("imperfection ")]
    assert len(singles) == len(SINGLE_IMPERFECTIONS) * len(IMPERFECTION_MAGNITUDES)
    for c in singles:
        _, name, mag = c.group.split()
        imp = c.spec.condition.imperfections
        lo, hi = HEALTHY_IMPERFECTIONS[name]
        bound = hi if abs(hi) >= abs(lo) else lo
        assert c.truth == "normal" and getattr(imp, name) == pytest.approx(float(mag) * bound)
        assert len(imp.active) == 1  # that imperfection alone
    drawn = [c for c in cases if not c.group.startswith("imperfection ")]
    assert all(len(c.spec.condition.imperfections.active) >= 6 for c in drawn)  # every case a real machine
    # the held-out draws are not the baseline's (a different generator)
    base = normal_variants(load_parameter_set("paper"), "driven-encoder", (22.0,), 20, seed=3)
    ecc_base = {s.condition.imperfections.encoder_eccentricity_um for s in base}
    assert not ecc_base & {c.spec.condition.imperfections.encoder_eccentricity_um for c in drawn}
    ideal = heldout_cases("driven-encoder", seed=3, normals=2, repeats=1, inside_hz=(22.0,), outside_hz=(),
                          imperfections=False)
    assert all(not c.spec.condition.imperfections.active for c in ideal)


@pytest.mark.parametrize("cylinder", [1, 2])
def test_simulated_misfire_names_its_cylinder(small_baseline, tmp_path, cylinder):
    # Truth: cylinder 1's firing and gas-exchange TDCs read off the same run's crank angle
    # (tests/simulator/tdc_truth.py). The baseline's healthy phasor comes from the simulator's
    # own reference.
    from simulator.presets import load_parameter_set
    from simulator.response import Condition, simulate
    from tests.simulator.tdc_truth import cylinder1_tdcs

    _, path = small_baseline
    cond = Condition(22.0, misfire_cylinder=cylinder, misfire_fraction=0.5)
    refs = cylinder1_tdcs(simulate(load_parameter_set(None), cond, duration_s=6.0))
    trace = tmp_path / "t.wav"
    res = runner.invoke(app, ["simulate", "--speed-hz", "22", "--duration-s", "6", "--condition", "misfire",
                              "--misfire-cylinder", str(cylinder), "--misfire-fraction", "0.5", "--seed", "99",
                              "--trace-out", str(trace), "--noise-v", "0.02", "--quiet"])
    assert res.exit_code == 0, res.stderr
    for ref in refs:
        res = runner.invoke(app, ["diagnose", str(trace), "--baseline", str(path), "--cycle-reference-s", str(ref),
                                  "--json"])
        assert res.exit_code == 0, res.stderr
        out = json.loads(res.stdout)
        assert out["verdict"] == "misfire" and out["cylinder"] == cylinder, out["notes"]


def test_baseline_chain_gives_the_array_synthesis_features_on_an_imperfect_encoder(monkeypatch):
    """The compiled synthesis leaves a baseline's features as they were, imperfections included.

    Truth: the former numpy synthesis (``tests/simulator/numpy_synthesis.py``) through the same
    extraction; a variant at the top of the healthy ranges (50 um eccentricity, 0.1 deg hole
    errors) and with noise, so every branch the encoder's imperfections take is read.
    """
    from service.pipeline import simulated
    from simulator.imperfections import Imperfections
    from simulator.response import Condition, simulate
    from tests.simulator.numpy_synthesis import reference_trace

    imp = Imperfections(encoder_eccentricity_um=50.0, encoder_eccentricity_phase_deg=70.0, hole_error_deg=0.1,
                        hole_error_seed=3)
    response = simulate(simulated.load_parameter_set("paper"), Condition(20.0, imperfections=imp), duration_s=3.0)
    compiled = simulated.features_of(response, "driven-encoder", noise_v=0.05, seed=9)
    monkeypatch.setattr(simulated, "synthesize_trace", reference_trace)
    former = simulated.features_of(response, "driven-encoder", noise_v=0.05, seed=9)
    assert compiled.to_dict() == former.to_dict()
    # and the imperfections are in it: the same run read through a perfect disc is far from it
    # (the eccentricity's carrier moves 1fd, its sidebands raise the index ~25-fold)
    perfect = simulated.features_of(response, "driven-encoder", noise_v=0.05, seed=9, imperfections=Imperfections())
    assert compiled.value("sideband_index") > 5 * perfect.value("sideband_index")


def test_the_operating_point_runs_every_variant_and_heldout_recording():
    """Mean load and backlash reach every run; each run's own imperfections stay as drawn."""
    from service.pipeline.simulated import OperatingPoint, normal_variants
    from simulator.errors import ConditionError
    from simulator.presets import load_parameter_set

    loaded = OperatingPoint(mean_load="propeller", backlash_um=103.0)
    base = load_parameter_set("paper")
    plain_specs = normal_variants(base, "driven-encoder", (20.0, 30.0), 3, seed=5)
    loaded_specs = normal_variants(base, "driven-encoder", (20.0, 30.0), 3, seed=5, operating=loaded)
    for a, b in zip(plain_specs, loaded_specs, strict=True):
        assert (b.condition.mean_load, b.condition.imperfections.backlash_um) == ("propeller", 103.0)
        assert a.condition.mean_load == "none" and a.condition.imperfections.backlash_um == 0.0
        assert b.condition.imperfections.to_dict() == {**a.condition.imperfections.to_dict(), "backlash_um": 103.0}
        assert b.condition.speed_hz == a.condition.speed_hz and b.seed == a.seed
    cases = heldout_cases("driven-encoder", seed=3, normals=2, repeats=1, inside_hz=(22.0,), outside_hz=(17.0,),
                          operating=loaded)
    assert all(c.spec.condition.mean_load == "propeller" and c.spec.condition.imperfections.backlash_um == 103.0
               for c in cases)
    assert OperatingPoint().apply(cases[0].spec.condition) is cases[0].spec.condition
    with pytest.raises(ConditionError, match="mean load"):
        OperatingPoint(mean_load="heavy")
    with pytest.raises(ConditionError):
        OperatingPoint(backlash_um=-1.0)


def test_a_loaded_baseline_from_the_cli_says_so(tmp_path):
    out = tmp_path / "loaded.json"
    res = runner.invoke(app, ["baseline", "simulate", "--out", str(out), "--speeds-hz", "30", "--variants", "2",
                              "--duration-s", "2", "--no-severity", "--mean-load", "propeller", "--backlash-um", "103",
                              "--quiet"])
    assert res.exit_code == 0, res.output
    bl = Baseline.load(out)
    assert bl.provenance.parameters["operating_point"] == {"mean_load": "propeller", "backlash_um": 103.0}
    res = runner.invoke(app, ["baseline", "simulate", "--out", str(out), "--mean-load", "heavy", "--quiet"])
    assert res.exit_code == 2 and "mean load" in res.stderr

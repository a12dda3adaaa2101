"""The reference asset's shipped baselines: what they hold, that the recipe rebuilds them, their install.

Truth for the rebuild: a fresh run of the simulator and the sensor chain at the
recipe's first grid speed (its variants are seeded per speed index and variant, so
the 20 Hz bands of a one-speed build are those of the full build); it must give
the shipped bands to rounding.
"""

from __future__ import annotations

import hashlib
import json
import math

import pytest
from sqlalchemy import select

from diagnostics.baseline import Baseline
from service.jobs.reference import install_reference_baselines
from service.pipeline import reference
from service.store.db import make_engine, make_session_factory, migrate
from service.store.models import Asset, Sensor
from service.store.models import Baseline as BaselineRow
from simulator.presets import load_parameter_set
from tests.service.conftest import FreshDatabase

SENSORS = reference.REFERENCE_SENSORS

pytestmark = pytest.mark.skipif(
    any(reference.shipped_file_text(s) is None for s in SENSORS), reason="this build ships no reference baselines"
)


@pytest.mark.parametrize("sensor", SENSORS)
def test_shipped_file_is_the_recipe(sensor: str) -> None:
    text = reference.shipped_file_text(sensor)
    assert text is not None
    doc = json.loads(text)
    assert doc["format"] == reference.FORMAT and doc["asset"] == "beta14-tmc40p" and doc["sensor"] == sensor
    assert doc["recipe"] == reference.RECIPE
    assert doc["generator"] == "scripts/make_reference_baselines.py"
    bl = Baseline.from_dict(doc["baseline"])  # a valid baseline of the library
    assert bl.sensor == sensor and bl.asset == "beta14-tmc40p"
    assert list(bl.grid_hz) == reference.RECIPE["speeds_hz"]
    assert bl.provenance.seed == reference.RECIPE["seed"]
    assert bl.provenance.parameters["variants"] == reference.RECIPE["variants"]
    paper = load_parameter_set(reference.RECIPE["parameters"])
    assert bl.provenance.parameters["parameter_set"] == paper.name
    assert bl.metadata["parameters"] == json.loads(json.dumps(paper.to_dict()))
    assert bl.severity is not None
    for g in bl.grid:
        assert {b.count for b in g.bands.values()} == {reference.RECIPE["variants"]}
        lo, hi = g.speed_range_hz
        assert lo <= g.crank_hz <= hi and hi - lo < 0.02 * g.crank_hz  # the ±0.5 % speed spread
    shipped = reference.load_shipped(sensor)
    assert shipped is not None
    assert shipped.provenance["sha256"] == hashlib.sha256(text.encode()).hexdigest()
    assert shipped.data == doc["baseline"]


@pytest.mark.slow
@pytest.mark.parametrize("sensor", SENSORS)
def test_fresh_build_of_first_speed_matches(sensor: str) -> None:
    shipped = reference.load_shipped(sensor)
    assert shipped is not None
    first = reference.RECIPE["speeds_hz"][0]
    fresh = reference.build_reference(sensor, speeds_hz=[first], with_severity=False)
    (got,) = fresh["grid"]
    want = shipped.data["grid"][0]
    assert got["crank_hz"] == want["crank_hz"] == first
    assert got["speed_range_hz"] == pytest.approx(want["speed_range_hz"], rel=1e-9)
    assert set(got["bands"]) == set(want["bands"])
    # Bit-equal on the machine that wrote the files; another CPU's floating-point kernels move every
    # value by up to ~3e-8 in its unit (deg/s; the indices are ratios), 1e-10 of the 0.5x line. A change
    # of the recipe (another seed, variant count or range) moves them by percents.
    for name, band in want["bands"].items():
        for stat, value in band.items():
            other = got["bands"][name][stat]
            if isinstance(value, float) and math.isfinite(value):
                assert other == pytest.approx(value, rel=1e-7, abs=1e-7), (name, stat)
            else:
                assert other == value, (name, stat)


def test_install_on_a_fresh_database(fresh_db: FreshDatabase) -> None:
    engine = make_engine(fresh_db.url)
    try:
        migrate(engine)
        sessions = make_session_factory(engine)
        with sessions.begin() as s:
            ids = install_reference_baselines(session=s)
        assert len(ids) == len(SENSORS)
        with sessions() as s:
            asset = s.scalars(select(Asset).where(Asset.name == "beta14-tmc40p")).one()
            sensors = {x.name: x for x in s.scalars(select(Sensor).where(Sensor.asset_id == asset.id))}
            for name in SENSORS:
                row = s.get(BaselineRow, sensors[name].active_baseline_id)
                assert row is not None and row.id in ids and row.source == "simulation" and row.job_id is None
                text = reference.shipped_file_text(name)
                assert text is not None
                assert row.provenance["sha256"] == hashlib.sha256(text.encode()).hexdigest()
                assert row.data == json.loads(text)["baseline"]
        with sessions.begin() as s:
            assert install_reference_baselines(session=s) == []  # active ones are left alone
        with sessions() as s:
            assert len(s.scalars(select(BaselineRow)).all()) == len(SENSORS)
    finally:
        engine.dispose()

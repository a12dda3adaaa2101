"""Database: one alembic history for SQLite and PostgreSQL, seeded reference asset, UTC times."""

from __future__ import annotations

import datetime as dt
import uuid

import pytest
from alembic.autogenerate import compare_metadata
from alembic.migration import MigrationContext
from numpy.testing import assert_allclose
from sqlalchemy import inspect, select, text

from service.store.db import downgrade, make_engine, make_session_factory, migrate
from service.store.models import Asset, Base, Job, Sensor
from tests.service.conftest import FreshDatabase

TABLES = {"assets", "sensors", "baselines", "recordings", "diagnoses", "jobs", "api_keys"}


class TestMigrations:
    def test_head_matches_models(self, fresh_db: FreshDatabase) -> None:
        engine = make_engine(fresh_db.url)
        migrate(engine)
        with engine.connect() as conn:
            ctx = MigrationContext.configure(conn, opts={"compare_type": True})
            assert compare_metadata(ctx, Base.metadata) == []
            assert TABLES <= set(inspect(conn).get_table_names())
        engine.dispose()

    def test_downgrade_and_upgrade_again(self, fresh_db: FreshDatabase) -> None:
        engine = make_engine(fresh_db.url)
        migrate(engine)
        downgrade(engine, "base")
        with engine.connect() as conn:
            assert TABLES.isdisjoint(inspect(conn).get_table_names())
        migrate(engine)
        migrate(engine)  # idempotent at head
        with make_session_factory(engine)() as s:
            assert s.scalars(select(Asset.name)).all() == ["beta14-tmc40p"]
        engine.dispose()

    def test_reference_asset_seeded(self, fresh_db: FreshDatabase) -> None:
        engine = make_engine(fresh_db.url)
        migrate(engine)
        with make_session_factory(engine)() as s:
            asset = s.scalars(select(Asset).where(Asset.name == "beta14-tmc40p")).one()
            assert (asset.pinion_teeth, asset.gear_teeth) == (22, 47)
            sensors = {x.name: x for x in s.scalars(select(Sensor).where(Sensor.asset_id == asset.id))}
        enc, pick = sensors["driven-encoder"], sensors["flywheel-pickup"]
        assert (enc.preset, enc.location, enc.pulses_per_rev) == (
            "driven-encoder",
            "driven-shaft",
            60,
        )
        assert_allclose(enc.threshold_v, 3.5, rtol=0)
        assert_allclose(enc.crank_ratio, 47 / 22, rtol=1e-12)
        assert (pick.pulses_per_rev, pick.threshold_v) == (86, None)  # adaptive level
        assert_allclose(pick.crank_ratio, 1.0, rtol=0)
        assert enc.active_baseline_id is None and pick.active_baseline_id is None
        engine.dispose()

    def test_sqlite_in_wal_mode(self, tmp_path) -> None:  # type: ignore[no-untyped-def]
        engine = make_engine(f"sqlite:///{tmp_path / 'sub' / 'x.db'}")
        migrate(engine)
        with engine.connect() as conn:
            assert conn.execute(text("PRAGMA journal_mode")).scalar() == "wal"
            assert conn.execute(text("PRAGMA foreign_keys")).scalar() == 1
        engine.dispose()


class TestUtcTimestamps:
    def test_aware_round_trip_in_utc(self, fresh_db: FreshDatabase) -> None:
        engine = make_engine(fresh_db.url)
        migrate(engine)
        sessions = make_session_factory(engine)
        t = dt.datetime(2026, 3, 1, 12, 30, tzinfo=dt.timezone(dt.timedelta(hours=5)))
        with sessions.begin() as s:
            s.add(Job(kind="store-audit", params={}, created_at=t))
        with sessions() as s:
            got = s.scalars(select(Job.created_at)).one()
        assert got.utcoffset() == dt.timedelta(0)
        assert got == t  # same instant
        assert got.hour == 7
        engine.dispose()

    def test_naive_refused(self, fresh_db: FreshDatabase) -> None:
        engine = make_engine(fresh_db.url)
        migrate(engine)
        sessions = make_session_factory(engine)
        with pytest.raises(Exception, match="timezone-aware"), sessions.begin() as s:
            s.add(Job(kind="store-audit", params={}, created_at=dt.datetime(2026, 1, 1)))
            s.flush()
        engine.dispose()


class TestReanalysisMigration:
    def test_existing_diagnoses_become_upload_judgements_and_downgrade_drops_reanalyses(
        self, fresh_db: FreshDatabase
    ) -> None:
        engine = make_engine(fresh_db.url)
        migrate(engine, "0007_instance_secrets")
        t = "2026-11-01 08:00:00"
        with engine.begin() as conn:
            sensor_id, asset_id = conn.execute(text("SELECT id, asset_id FROM sensors ORDER BY id")).first()  # type: ignore[misc]
            conn.execute(text(
                "INSERT INTO recordings (asset_id, sensor_id, sha256, read_key, size_bytes, filename, format, "
                "sample_rate_hz, recorded_at, uploaded_at, note, extraction) VALUES (:a, :s, :h, '', 1, '', 'npy', "
                "1e5, :t, :t, '', '{}')"), {"a": asset_id, "s": sensor_id, "h": "0" * 64, "t": t})
            rec_id = conn.execute(text("SELECT id FROM recordings")).scalar()
            conn.execute(text(
                "INSERT INTO diagnoses (recording_id, asset_id, sensor_id, verdict, findings, detail, recorded_at, "
                "created_at) VALUES (:r, :a, :s, 'no-baseline', '[]', '{}', :t, :t)"),
                {"r": rec_id, "a": asset_id, "s": sensor_id, "t": t})
            conn.execute(text(
                "INSERT INTO diagnoses (recording_id, asset_id, sensor_id, verdict, findings, detail, recorded_at, "
                "created_at) VALUES (:r, :a, :s, 'no-baseline', '[]', '{}', :t, :t)"),
                {"r": rec_id, "a": asset_id, "s": sensor_id, "t": t})  # two without a baseline never collide
        migrate(engine)
        with engine.begin() as conn:
            assert conn.execute(text("SELECT job_id FROM diagnoses")).scalars().all() == [None, None]
            job_id = conn.execute(text(
                "INSERT INTO jobs (kind, status, progress, params, created_at) "
                "VALUES ('recordings-reanalyse', 'succeeded', 1, '{}', :t) RETURNING id"), {"t": t}).scalar()
            conn.execute(text(
                "INSERT INTO diagnoses (recording_id, asset_id, sensor_id, verdict, findings, detail, recorded_at, "
                "created_at, job_id) VALUES (:r, :a, :s, 'normal', '[]', '{}', :t, :t, :j)"),
                {"r": rec_id, "a": asset_id, "s": sensor_id, "t": t, "j": job_id})
        downgrade(engine, "0007_instance_secrets")
        with engine.connect() as conn:
            assert conn.execute(text("SELECT verdict FROM diagnoses")).scalars().all() == ["no-baseline"] * 2
            assert "job_id" not in {c["name"] for c in inspect(conn).get_columns("diagnoses")}
        engine.dispose()


class TestBaselineMismatchMigration:
    """The verdict check admits ``baseline-mismatch`` after 0009 and refuses it (and any unknown
    word) before; rows stored before are kept; a downgrade turns the new verdict into
    ``no-baseline`` (no judgement) so the older check holds."""

    def _insert(self, conn, verdict: str) -> None:  # type: ignore[no-untyped-def]
        t = "2026-12-01 08:00:00"
        sensor_id, asset_id = conn.execute(text("SELECT id, asset_id FROM sensors ORDER BY id")).first()
        conn.execute(text(
            "INSERT INTO recordings (asset_id, sensor_id, sha256, read_key, size_bytes, filename, format, "
            "sample_rate_hz, recorded_at, uploaded_at, note, extraction) VALUES (:a, :s, :h, '', 1, '', 'npy', "
            "1e5, :t, :t, '', '{}')"), {"a": asset_id, "s": sensor_id, "h": uuid.uuid4().hex * 2, "t": t})
        rec_id = conn.execute(text("SELECT max(id) FROM recordings")).scalar()
        conn.execute(text(
            "INSERT INTO diagnoses (recording_id, asset_id, sensor_id, verdict, findings, detail, recorded_at, "
            "created_at) VALUES (:r, :a, :s, :v, '[]', '{}', :t, :t)"),
            {"r": rec_id, "a": asset_id, "s": sensor_id, "v": verdict, "t": t})

    def test_check_admits_the_new_verdict_and_downgrade_maps_it(self, fresh_db: FreshDatabase) -> None:
        engine = make_engine(fresh_db.url)
        migrate(engine, "0008_reanalysis")
        with engine.begin() as conn:
            self._insert(conn, "misfire")
        with pytest.raises(Exception, match=r"(?i)check"), engine.begin() as conn:
            self._insert(conn, "baseline-mismatch")
        migrate(engine)
        with engine.begin() as conn:
            self._insert(conn, "baseline-mismatch")
        with pytest.raises(Exception, match=r"(?i)check"), engine.begin() as conn:
            self._insert(conn, "bogus")
        with engine.connect() as conn:
            assert conn.execute(text("SELECT verdict FROM diagnoses ORDER BY id")).scalars().all() == [
                "misfire", "baseline-mismatch"]
        downgrade(engine, "0008_reanalysis")
        with engine.connect() as conn:
            assert conn.execute(text("SELECT verdict FROM diagnoses ORDER BY id")).scalars().all() == [
                "misfire", "no-baseline"]
        with pytest.raises(Exception, match=r"(?i)check"), engine.begin() as conn:
            self._insert(conn, "baseline-mismatch")
        migrate(engine)
        engine.dispose()
